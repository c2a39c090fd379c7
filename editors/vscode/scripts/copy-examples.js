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
const missing = [];
for (const name of fs.readdirSync(source)) {
  if (name.endsWith(".blk")) {
    fs.copyFileSync(path.join(source, name), path.join(target, name));
    if (!fs.existsSync(path.join(target, `${name}.snap`))) {
      missing.push(name);
    }
  }
}
if (missing.length > 0 && process.env.CI) {
  console.error(`no grammar snapshot for ${missing.join(", ")}: regenerate and review them`);
  process.exit(1);
}
