// Copy the repository's examples next to their grammar snapshots (tests/examples/*.snap),
// so that the snapshot test tokenizes the current examples, not stale copies.
const fs = require("fs");
const path = require("path");

const source = path.join(__dirname, "..", "..", "..", "examples");
const target = path.join(__dirname, "..", "tests", "examples");
fs.mkdirSync(target, { recursive: true });
for (const name of fs.readdirSync(source)) {
  if (name.endsWith(".blk")) {
    fs.copyFileSync(path.join(source, name), path.join(target, name));
  }
}
