//! Hand-written lexer: source text to tokens tagged with 1-based columns.

use super::ExprError;

/// A token kind.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Tok {
    Num(f64),
    Ident(String),
    /// `scope.name`, written without spaces around the dot.
    Scoped(String, String),
    LParen,
    RParen,
    Comma,
    Plus,
    Minus,
    Star,
    Slash,
    Caret,
    Lt,
    Le,
    Gt,
    Ge,
    EqEq,
    Ne,
    AndAnd,
    OrOr,
    Bang,
    Eof,
}

impl Tok {
    /// How the token is shown in error messages.
    pub(crate) fn describe(&self) -> String {
        let s = match self {
            Tok::Num(v) => return format!("number `{v}`"),
            Tok::Ident(n) => return format!("`{n}`"),
            Tok::Scoped(a, b) => return format!("`{a}.{b}`"),
            Tok::LParen => "(",
            Tok::RParen => ")",
            Tok::Comma => ",",
            Tok::Plus => "+",
            Tok::Minus => "-",
            Tok::Star => "*",
            Tok::Slash => "/",
            Tok::Caret => "^",
            Tok::Lt => "<",
            Tok::Le => "<=",
            Tok::Gt => ">",
            Tok::Ge => ">=",
            Tok::EqEq => "==",
            Tok::Ne => "!=",
            Tok::AndAnd => "&&",
            Tok::OrOr => "||",
            Tok::Bang => "!",
            Tok::Eof => return "end of expression".to_string(),
        };
        format!("`{s}`")
    }
}

/// A token and the 1-based character column where it starts.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Token {
    pub tok: Tok,
    pub col: usize,
}

fn is_ident_start(c: char) -> bool {
    c.is_ascii_alphabetic() || c == '_'
}

fn is_ident_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// Split `src` into tokens, ending with [`Tok::Eof`] (whose column is one
/// past the last character).
pub(crate) fn lex(src: &str) -> Result<Vec<Token>, ExprError> {
    let chars: Vec<char> = src.chars().collect();
    let mut toks = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let col = i + 1;
        let next = chars.get(i + 1).copied();
        if c.is_whitespace() {
            i += 1;
            continue;
        }
        if c.is_ascii_digit() || (c == '.' && next.is_some_and(|d| d.is_ascii_digit())) {
            let (v, end) = lex_number(src, &chars, i)?;
            toks.push(Token {
                tok: Tok::Num(v),
                col,
            });
            i = end;
            continue;
        }
        if is_ident_start(c) {
            let end = scan_ident(&chars, i);
            let name: String = chars[i..end].iter().collect();
            let scoped = chars.get(end) == Some(&'.')
                && chars.get(end + 1).is_some_and(|&d| is_ident_start(d));
            if scoped {
                let end2 = scan_ident(&chars, end + 1);
                let var: String = chars[end + 1..end2].iter().collect();
                toks.push(Token {
                    tok: Tok::Scoped(name, var),
                    col,
                });
                i = end2;
            } else {
                toks.push(Token {
                    tok: Tok::Ident(name),
                    col,
                });
                i = end;
            }
            continue;
        }
        let two = |second: char| next == Some(second);
        let (tok, len) = match c {
            '(' => (Tok::LParen, 1),
            ')' => (Tok::RParen, 1),
            ',' => (Tok::Comma, 1),
            '+' => (Tok::Plus, 1),
            '-' => (Tok::Minus, 1),
            '*' => (Tok::Star, 1),
            '/' => (Tok::Slash, 1),
            '^' => (Tok::Caret, 1),
            '<' if two('=') => (Tok::Le, 2),
            '<' => (Tok::Lt, 1),
            '>' if two('=') => (Tok::Ge, 2),
            '>' => (Tok::Gt, 1),
            '=' if two('=') => (Tok::EqEq, 2),
            '!' if two('=') => (Tok::Ne, 2),
            '!' => (Tok::Bang, 1),
            '&' if two('&') => (Tok::AndAnd, 2),
            '|' if two('|') => (Tok::OrOr, 2),
            '=' => return Err(ExprError::parse(src, col, "expected `==`, found `=`")),
            '&' => return Err(ExprError::parse(src, col, "expected `&&`, found `&`")),
            '|' => return Err(ExprError::parse(src, col, "expected `||`, found `|`")),
            other => {
                return Err(ExprError::parse(
                    src,
                    col,
                    format!("unexpected character `{other}`"),
                ))
            }
        };
        toks.push(Token { tok, col });
        i += len;
    }
    toks.push(Token {
        tok: Tok::Eof,
        col: chars.len() + 1,
    });
    Ok(toks)
}

fn scan_ident(chars: &[char], start: usize) -> usize {
    let mut end = start;
    while end < chars.len() && is_ident_char(chars[end]) {
        end += 1;
    }
    end
}

/// Lex a number starting at `start`: `digits [. digits] [e [+-] digits]` or
/// `. digits [...]`. Returns the value and the index just past it.
fn lex_number(src: &str, chars: &[char], start: usize) -> Result<(f64, usize), ExprError> {
    let digits = |mut j: usize| {
        while j < chars.len() && chars[j].is_ascii_digit() {
            j += 1;
        }
        j
    };
    let mut end = digits(start);
    if chars.get(end) == Some(&'.') {
        end = digits(end + 1);
    }
    if matches!(chars.get(end), Some('e' | 'E')) {
        let mut j = end + 1;
        if matches!(chars.get(j), Some('+' | '-')) {
            j += 1;
        }
        let k = digits(j);
        if k == j {
            return Err(ExprError::parse(
                src,
                end + 1,
                "malformed number: exponent needs digits",
            ));
        }
        end = k;
    }
    let text: String = chars[start..end].iter().collect();
    match text.parse::<f64>() {
        Ok(v) => Ok((v, end)),
        Err(_) => Err(ExprError::parse(
            src,
            start + 1,
            format!("malformed number `{text}`"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(s: &str) -> Vec<Tok> {
        lex(s).unwrap().into_iter().map(|t| t.tok).collect()
    }

    #[test]
    fn numbers_and_names() {
        assert_eq!(
            kinds("3 2.5 1e-3 .5 1E+2 7."),
            vec![
                Tok::Num(3.0),
                Tok::Num(2.5),
                Tok::Num(1e-3),
                Tok::Num(0.5),
                Tok::Num(100.0),
                Tok::Num(7.0),
                Tok::Eof
            ]
        );
        assert_eq!(
            kinds("v_r other.x1"),
            vec![
                Tok::Ident("v_r".into()),
                Tok::Scoped("other".into(), "x1".into()),
                Tok::Eof
            ]
        );
    }

    #[test]
    fn operators_and_columns() {
        let t = lex("a<=b && !c").unwrap();
        let cols: Vec<usize> = t.iter().map(|t| t.col).collect();
        assert_eq!(cols, vec![1, 2, 4, 6, 9, 10, 11]);
        assert_eq!(t[1].tok, Tok::Le);
        assert_eq!(t[3].tok, Tok::AndAnd);
    }

    #[test]
    fn lex_errors_have_columns() {
        assert_eq!(lex("x = 1").unwrap_err().column(), 3);
        assert_eq!(lex("a & b").unwrap_err().column(), 3);
        assert_eq!(lex("2e+").unwrap_err().column(), 2);
        assert_eq!(lex("x $ y").unwrap_err().column(), 3);
        assert_eq!(lex("é + $").unwrap_err().column(), 1);
    }
}
