// Print the Khronos glTF Validator's JSON report for one .glb/.gltf file.
//   node tools/validate.mjs FILE [MAX_ISSUES]
// Exit code 0 when the report was produced (whatever it says), 2 on bad usage or an unreadable file.
import { readFile } from 'node:fs/promises';
import path from 'node:path';
import * as validator from 'gltf-validator';

const [file, maxIssues] = process.argv.slice(2);
if (!file) {
  console.error('usage: node tools/validate.mjs FILE [MAX_ISSUES]');
  process.exit(2);
}
try {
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
