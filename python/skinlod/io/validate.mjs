// Print the Khronos glTF Validator's JSON report for one .glb/.gltf file.
//   node validate.mjs FILE MAX_ISSUES VALIDATOR_DIR
// VALIDATOR_DIR is the npm package's folder (node_modules/gltf-validator), found by skinlod.io.validator
// wherever it is installed (a checkout's tools/, a global npm install), so this script ships in the wheel.
// Exit code 0 when the report was produced (whatever it says), 2 on bad usage or an unreadable file.
import { readFile } from 'node:fs/promises';
import { createRequire } from 'node:module';
import path from 'node:path';

const [file, maxIssues, validatorDir] = process.argv.slice(2);
if (!file || !validatorDir) {
  console.error('usage: node validate.mjs FILE MAX_ISSUES VALIDATOR_DIR');
  process.exit(2);
}
try {
  const validator = createRequire(import.meta.url)(path.resolve(validatorDir));
  const bytes = await readFile(file);
  const report = await validator.validateBytes(new Uint8Array(bytes), {
    uri: path.basename(file),
    maxIssues: Number(maxIssues ?? 1000),
    externalResourceFunction: async (uri) =>
      new Uint8Array(await readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)))),
  });
  process.stdout.write(JSON.stringify(report) + '\n');
} catch (error) {
  console.error(`validate.mjs: ${file}: ${error}`);
  process.exit(2);
}
