// Validate glTF files with the Khronos glTF-Validator: node validate.js FILE...
// Prints one JSON object per file: {file, numErrors, numWarnings, numInfos, numHints, messages}.
'use strict';
const fs = require('fs');
const validator = require('gltf-validator');

async function main(files) {
  for (const file of files) {
    const data = new Uint8Array(fs.readFileSync(file));
    const report = await validator.validateBytes(data, {
      uri: file,
      maxIssues: 100,
      // An embedded-only GLB never asks for external resources; fail if it does.
      externalResourceFunction: (uri) => Promise.reject(new Error(`external resource requested: ${uri}`)),
    });
    const issues = report.issues;
    process.stdout.write(JSON.stringify({
      file,
      numErrors: issues.numErrors,
      numWarnings: issues.numWarnings,
      numInfos: issues.numInfos,
      numHints: issues.numHints,
      messages: issues.messages,
    }) + '\n');
  }
}

main(process.argv.slice(2)).catch((err) => { process.stderr.write(String(err) + '\n'); process.exit(1); });
