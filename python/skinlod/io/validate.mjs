// Print the Khronos glTF Validator's JSON report of each .glb/.gltf file, one line per file, in order.
//   node validate.mjs MAX_ISSUES VALIDATOR_DIR FILE [FILE ...]
// VALIDATOR_DIR is the npm package's folder (node_modules/gltf-validator), found by skinlod.io.validator
// wherever it is installed (a checkout's tools/, a global npm install), so this script ships in the wheel.
// One process for many files: the validator's start-up (about 0.3 s) is paid once.
// A file that cannot be read gives a line {"skinlodError": "..."}. Exit code 0 when every line was
// written (whatever the reports say), 2 on bad usage or when the validator cannot be loaded.
import { readFile } from 'node:fs/promises';
import { createRequire } from 'node:module';
import path from 'node:path';

const [maxIssues, validatorDir, ...files] = process.argv.slice(2);
if (!validatorDir || files.length === 0) {
  console.error('usage: node validate.mjs MAX_ISSUES VALIDATOR_DIR FILE [FILE ...]');
  process.exit(2);
}
let validator;
try {
  validator = createRequire(import.meta.url)(path.resolve(validatorDir));
} catch (error) {
  console.error(`validate.mjs: cannot load the validator from ${validatorDir}: ${error}`);
  process.exit(2);
}
for (const file of files) {
  let line;
  try {
    const bytes = await readFile(file);
    const report = await validator.validateBytes(new Uint8Array(bytes), {
      uri: path.basename(file),
      maxIssues: Number(maxIssues ?? 1000),
      externalResourceFunction: async (uri) =>
        new Uint8Array(await readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)))),
    });
    line = JSON.stringify(report);
  } catch (error) {
    line = JSON.stringify({ skinlodError: `${file}: ${error}` });
  }
  process.stdout.write(line + '\n');
}
