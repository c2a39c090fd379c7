// Copy the repository's examples next to their grammar snapshots (tests/examples/*.snap),
// so that the snapshot test tokenizes the current examples, not stale copies. Under CI an
// example without a committed snapshot fails (the snapshot tool would silently write one);
// regenerate with `npx vscode-tmgrammar-snap -g syntaxes/blk.tmLanguage.json
// "tests/examples/*.blk" --updateSnapshot` and review the diff.
const fs = require("fs");
const path = require("path");

const source = path.join(__dirname, "..", "..", "..", "examples");
const target = path.join(__dirname, "..", "tests", "examples");
fs.mkdirSync(target, { recursive: true });
// Examples in a subfolder (examples/nesc/atmos_01.blk) are copied flat, named after the
// folder (nesc_atmos_01.blk), one level deep.
const files = [];
for (const name of fs.readdirSync(source)) {
  const full = path.join(source, name);
  if (fs.statSync(full).isDirectory()) {
    for (const inner of fs.readdirSync(full)) {
      if (inner.endsWith(".blk")) {
        files.push([path.join(full, inner), `${name}_${inner}`]);
      }
    }
  } else if (name.endsWith(".blk")) {
    files.push([full, name]);
  }
}
const missing = [];
for (const [from, name] of files) {
  fs.copyFileSync(from, path.join(target, name));
  if (!fs.existsSync(path.join(target, `${name}.snap`))) {
    missing.push(name);
  }
}
if (missing.length > 0 && process.env.CI) {
  console.error(`no grammar snapshot for ${missing.join(", ")}: regenerate and review them`);
  process.exit(1);
}
