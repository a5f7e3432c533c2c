//! The house imports downwards only: every `crate::` path in the library's
//! code (unit tests aside: `#[cfg(test)]` items and the files of test
//! modules) names a module on a lower floor than its own, with the floors
//! read from docs/ARCHITECTURE.md. A new back-edge fails here, naming the
//! file and the path.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The floors of docs/ARCHITECTURE.md's ```layers block, bottom first:
/// module name → floor number.
fn floors() -> BTreeMap<String, usize> {
    let doc = std::fs::read_to_string(Path::new(ROOT).join("docs/ARCHITECTURE.md")).unwrap();
    let start = doc
        .find("```layers")
        .expect("docs/ARCHITECTURE.md has a ```layers block");
    let body = &doc[start + "```layers".len()..];
    let body = &body[..body.find("```").expect("the layers block is closed")];
    let mut out = BTreeMap::new();
    // The block lists the top floor first, as the picture does.
    let lines: Vec<&str> = body
        .lines()
        .map(|l| l.split('#').next().unwrap().trim())
        .filter(|l| !l.is_empty())
        .collect();
    for (floor, line) in lines.iter().rev().enumerate() {
        for m in line.split_whitespace() {
            assert!(
                out.insert(m.to_string(), floor).is_none(),
                "{m} is on two floors"
            );
        }
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The top-level module a file under src/ belongs to (`lib` and `main` for the roots).
fn module_of(rel: &Path) -> String {
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy();
    first.trim_end_matches(".rs").to_string()
}

/// The names of the out-of-line test modules a file declares
/// (`#[cfg(test)] mod NAME;`): their files are unit tests, not library code.
fn test_modules(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("#[cfg(test)]") {
        rest = &rest[i + "#[cfg(test)]".len()..];
        let item = rest.trim_start();
        if let Some(m) = item.strip_prefix("mod ") {
            let name: String = m
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if m[name.len()..].trim_start().starts_with(';') {
                out.push(name);
            }
        }
    }
    out
}

/// The file's text without its unit tests (every item under `#[cfg(test)]`:
/// a declaration up to its `;`, a block up to its matching brace) and
/// without comments, which may name any module (links, examples).
fn library_code(text: &str) -> String {
    let mut code = String::new();
    let mut rest = text;
    while let Some(i) = rest.find("#[cfg(test)]") {
        code.push_str(&rest[..i]);
        let item = &rest[i + "#[cfg(test)]".len()..];
        // The item ends at the first `;` outside braces or at the brace that
        // closes its first block.
        let mut depth = 0i64;
        let mut end = item.len();
        for (k, c) in item.char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = k + 1;
                        break;
                    }
                }
                ';' if depth == 0 => {
                    end = k + 1;
                    break;
                }
                _ => {}
            }
        }
        rest = &item[end..];
    }
    code.push_str(rest);
    code.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The module names after `crate::` in `code`.
fn crate_paths(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in code.lines() {
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            let after = &rest[i + "crate::".len()..];
            let name: String = after
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.push(name);
            }
            rest = after;
        }
    }
    out
}

#[test]
fn modules_import_downwards_only() {
    let floors = floors();
    let src = Path::new(ROOT).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    // Files of out-of-line test modules, by path.
    let mut tests = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let dir = if f
            .file_name()
            .is_some_and(|n| n == "mod.rs" || n == "lib.rs")
        {
            f.parent().unwrap().to_path_buf()
        } else {
            f.with_extension("")
        };
        for m in test_modules(&text) {
            tests.push(dir.join(format!("{m}.rs")));
            tests.push(dir.join(m).join("mod.rs"));
        }
    }
    let mut back = Vec::new();
    for f in &files {
        if tests.contains(f) {
            continue;
        }
        let rel = f.strip_prefix(&src).unwrap();
        let own = module_of(rel);
        if own == "lib" || own == "main" {
            continue;
        }
        let Some(&floor) = floors.get(&own) else {
            panic!(
                "src/{}: module '{own}' is not in docs/ARCHITECTURE.md's layers block",
                rel.display()
            );
        };
        let code = library_code(&std::fs::read_to_string(f).unwrap());
        for target in crate_paths(&code) {
            if target == own {
                continue;
            }
            let Some(&to) = floors.get(&target) else {
                panic!(
                    "src/{}: 'crate::{target}' is not in the layers block",
                    rel.display()
                );
            };
            if to >= floor {
                back.push(format!(
                    "src/{} (floor {floor}, {own}) uses crate::{target} (floor {to})",
                    rel.display()
                ));
            }
        }
    }
    back.sort();
    back.dedup();
    assert!(
        back.is_empty(),
        "imports that do not run downwards:\n  {}",
        back.join("\n  ")
    );
}

#[test]
fn every_module_is_on_a_floor() {
    let floors = floors();
    let lib = std::fs::read_to_string(Path::new(ROOT).join("src/lib.rs")).unwrap();
    for line in lib.lines() {
        let t = line.trim();
        let decl = t
            .strip_prefix("pub mod ")
            .or_else(|| t.strip_prefix("mod "));
        if let Some(d) = decl {
            let name = d.trim_end_matches(';').trim();
            assert!(
                floors.contains_key(name),
                "module '{name}' of src/lib.rs is not in docs/ARCHITECTURE.md's layers block"
            );
        }
    }
}
