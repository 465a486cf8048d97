#!/usr/bin/env node
// Validate glTF files with the Khronos glTF-Validator (npm package `gltf-validator`), all in one
// process: node scripts/validate-gltf.js FILE.glb|FILE.gltf ...
//
// Prints one JSON object, {"validatorVersion": "...", "files": {FILE: {"numErrors": n,
// "numWarnings": n, "numInfos": n, "numHints": n, "messages": [...]}}}, messages being the
// errors and warnings only (severity 0 and 1). Exit status 0 when every file has no error and no
// warning, 1 otherwise, 2 when the validator is not installed or a file cannot be read.
//
// The package is looked for in the repository's .tools/node_modules (where scripts/setup installs
// it), then wherever node's own resolution finds it (NODE_PATH).
"use strict";

const fs = require("fs");
const path = require("path");

function loadValidator() {
  const local = path.join(__dirname, "..", ".tools", "node_modules", "gltf-validator");
  for (const where of [local, "gltf-validator"]) {
    try {
      return require(where);
    } catch (err) {
      if (err.code !== "MODULE_NOT_FOUND") throw err;
    }
  }
  process.stderr.write(
    "validate-gltf: the npm package gltf-validator is not installed (run scripts/setup)\n"
  );
  process.exit(2);
}

async function validateFile(validator, file) {
  const bytes = new Uint8Array(fs.readFileSync(file));
  const folder = path.dirname(path.resolve(file));
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 0, // no limit
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.resolve(folder, decodeURIComponent(uri)), (err, data) =>
          err ? reject(err.toString()) : resolve(new Uint8Array(data))
        );
      }),
  });
  const issues = report.issues;
  return {
    report,
    summary: {
      numErrors: issues.numErrors,
      numWarnings: issues.numWarnings,
      numInfos: issues.numInfos,
      numHints: issues.numHints,
      messages: issues.messages.filter((m) => m.severity <= 1),
    },
  };
}

async function main(files) {
  if (files.length === 0) {
    process.stderr.write("usage: node scripts/validate-gltf.js FILE.glb|FILE.gltf ...\n");
    process.exit(2);
  }
  const validator = loadValidator();
  const out = { validatorVersion: validator.version(), files: {} };
  let clean = true;
  for (const file of files) {
    let result;
    try {
      result = await validateFile(validator, file);
    } catch (err) {
      process.stderr.write(`validate-gltf: ${file}: ${err}\n`);
      process.exit(2);
    }
    out.files[file] = result.summary;
    if (result.summary.numErrors > 0 || result.summary.numWarnings > 0) clean = false;
  }
  process.stdout.write(JSON.stringify(out, null, 1) + "\n");
  process.exit(clean ? 0 : 1);
}

main(process.argv.slice(2));
