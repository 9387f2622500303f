// Validate a .glb with the Khronos glTF-Validator (npm gltf-validator); print its report as JSON.
// Usage: node tests/gltf_validate.mjs FILE.glb
import { readFileSync } from 'node:fs';
import { createRequire } from 'node:module';

const require = createRequire(import.meta.url);
const validator = require('gltf-validator');
const file = process.argv[2];
const bytes = new Uint8Array(readFileSync(file));
const report = await validator.validateBytes(bytes, { uri: file, maxIssues: 200 });
console.log(JSON.stringify(report));
