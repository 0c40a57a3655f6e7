//! The crate's layering, as `src/lib.rs` states it: the library's top-level modules in order,
//! bottom to top, where a module may use only the modules below it. This test reads that list
//! from the crate docs and every `crate::MODULE` path in the library's non-test code, and fails
//! on a path that points up or sideways (an import loop in the making), naming the file and
//! line.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

/// The marker line in `src/lib.rs` after which the layer list follows, up to a blank doc line.
const MARKER: &str = "## Layers";

/// The layers as `src/lib.rs` lists them: after [`MARKER`], each numbered doc line (`1. …`) is
/// one layer, its module the line's first word in backticks; the list ends at the first blank
/// doc line after it.
fn layers(lib: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut lines = lib.lines().skip_while(|l| !l.contains(MARKER));
    assert!(
        lines.next().is_some(),
        "src/lib.rs has no `{MARKER}` section"
    );
    for l in lines {
        let Some(doc) = l.strip_prefix("//!") else {
            break;
        };
        let doc = doc.trim();
        if doc.is_empty() && !out.is_empty() {
            break;
        }
        let numbered = doc
            .split_once(". ")
            .is_some_and(|(n, _)| !n.is_empty() && n.chars().all(|c| c.is_ascii_digit()));
        if !numbered {
            continue;
        }
        let name = doc.split('`').nth(1).unwrap_or("").to_string();
        assert!(
            !name.is_empty() && name.chars().all(|c| c.is_ascii_lowercase() || c == '_'),
            "src/lib.rs: layer line without a module in backticks: {doc}"
        );
        out.push(vec![name]);
    }
    out
}

/// The `pub mod NAME;` declarations of `src/lib.rs`.
fn declared_modules(lib: &str) -> BTreeSet<String> {
    lib.lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod "))
        .map(|s| s.trim_end_matches(';').to_string())
        .collect()
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The non-test lines of a source file, numbered from 1: an item after `#[cfg(test)]` is
/// skipped (a one-line `mod x;` or a braced block), and so are comment lines. Returns the
/// names of test-only child modules declared as `mod x;` too.
fn code_lines(text: &str) -> (Vec<(usize, String)>, Vec<String>) {
    let mut out = Vec::new();
    let mut test_mods = Vec::new();
    let mut lines = text.lines().enumerate();
    while let Some((i, line)) = lines.next() {
        let t = line.trim();
        if t == "#[cfg(test)]" {
            let mut depth = 0i64;
            for (_, l) in lines.by_ref() {
                let lt = l.trim();
                if depth == 0 && lt.starts_with("#[") {
                    continue;
                }
                if depth == 0 && lt.ends_with(';') && !lt.contains('{') {
                    if let Some(m) = lt.strip_prefix("mod ").or(lt.strip_prefix("pub mod ")) {
                        test_mods.push(m.trim_end_matches(';').to_string());
                    }
                    break;
                }
                depth += l.matches('{').count() as i64 - l.matches('}').count() as i64;
                if depth <= 0 && l.contains('}') {
                    break;
                }
            }
            continue;
        }
        if t.starts_with("//") {
            continue;
        }
        out.push((i + 1, line.to_string()));
    }
    (out, test_mods)
}

/// Top-level module names a line refers to through `crate::NAME`.
fn crate_refs(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = line;
    while let Some(k) = rest.find("crate::") {
        let before = rest[..k].chars().last();
        rest = &rest[k + "crate::".len()..];
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_') {
            continue; // e.g. `sphice_crate::`
        }
        if let Some(list) = rest.strip_prefix('{') {
            // `use crate::{a::x, b::y}`: the first segment of every comma-separated path.
            let body = list.split('}').next().unwrap_or("");
            for part in body.split(',') {
                let name: String = part
                    .trim()
                    .chars()
                    .take_while(|c| c.is_ascii_lowercase() || *c == '_' || c.is_ascii_digit())
                    .collect();
                if !name.is_empty() {
                    out.push(name);
                }
            }
            continue;
        }
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_lowercase() || *c == '_' || c.is_ascii_digit())
            .collect();
        if !name.is_empty() {
            out.push(name);
        }
    }
    out
}

#[test]
fn every_module_uses_only_the_layers_below_it() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let lib = fs::read_to_string(root.join("src/lib.rs")).unwrap();
    let layers = layers(&lib);
    let rank = |m: &str| layers.iter().position(|l| l.iter().any(|x| x == m));
    let declared = declared_modules(&lib);
    let listed: BTreeSet<String> = layers.iter().flatten().cloned().collect();
    assert_eq!(
        declared, listed,
        "src/lib.rs: the `{MARKER}` list must name every `pub mod` exactly once"
    );
    assert_eq!(
        listed.len(),
        layers.iter().map(Vec::len).sum::<usize>(),
        "src/lib.rs: a module is listed in two layers"
    );

    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    let mut test_only: BTreeSet<PathBuf> = BTreeSet::new();
    let mut bad = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(root.join("src")).unwrap();
        let first = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        if first == "bin" || rel == Path::new("lib.rs") {
            continue;
        }
        let text = fs::read_to_string(f).unwrap();
        let (lines, test_mods) = code_lines(&text);
        let dir = if f.file_name().is_some_and(|n| n == "mod.rs") {
            f.parent().unwrap().to_path_buf()
        } else {
            f.with_extension("")
        };
        for m in test_mods {
            test_only.insert(dir.join(format!("{m}.rs")));
            test_only.insert(dir.join(&m).join("mod.rs"));
        }
        if test_only.contains(f) {
            continue;
        }
        let me = first.trim_end_matches(".rs").to_string();
        let Some(my_rank) = rank(&me) else {
            bad.push(format!(
                "{}: module `{me}` is not in src/lib.rs's layers",
                rel.display()
            ));
            continue;
        };
        for (n, line) in lines {
            for r in crate_refs(&line) {
                if r == me || r == "VERSION" {
                    continue;
                }
                match rank(&r) {
                    Some(k) if k < my_rank => {}
                    Some(_) => bad.push(format!(
                        "src/{}:{n}: `{me}` uses `{r}`, which is not below it in src/lib.rs's layers: {}",
                        rel.display(),
                        line.trim()
                    )),
                    None => {}
                }
            }
        }
    }
    assert!(
        bad.is_empty(),
        "imports against the layering:\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_checker_sees_paths_in_use_lists_and_skips_tests() {
    assert_eq!(
        crate_refs("use crate::geo::{Projection, in_ring};"),
        ["geo"]
    );
    assert_eq!(
        crate_refs("use crate::{cells::Cells, io::iabp::BuoyRecord};"),
        ["cells", "io"]
    );
    assert_eq!(
        crate_refs("let x = crate::sph::kernel(crate::base::DAY_S);"),
        ["sph", "base"]
    );
    let (lines, mods) = code_lines(
        "use crate::a;\n#[cfg(test)]\nmod helpers;\nfn f() {}\n#[cfg(test)]\nmod tests {\n    use crate::z;\n}\n",
    );
    let kept: Vec<&str> = lines.iter().map(|(_, l)| l.as_str()).collect();
    assert_eq!(kept, ["use crate::a;", "fn f() {}"]);
    assert_eq!(mods, ["helpers"]);
}
