// Pose a .glb with three.js (GLTFLoader + AnimationMixer + CPU skinning) and print every skinned mesh's
// world-space vertex positions as JSON: what a three.js game would draw. Each entry names its glTF mesh
// and primitive (the loader makes one three.js mesh per primitive).
//   node tools/three_pose.mjs FILE.glb CLIP TIME     (CLIP -1: the rest pose)
// Textures are left out (no DOM here to decode images; they do not move vertices).
// Exit code 0 with the JSON on stdout, 2 on bad usage or a file three.js cannot load.
import { readFile } from 'node:fs/promises';
import * as THREE from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';

const [file, clipText, timeText] = process.argv.slice(2);
if (!file || clipText === undefined || timeText === undefined) {
  console.error('usage: node tools/three_pose.mjs FILE.glb CLIP TIME');
  process.exit(2);
}

// The GLB with its JSON chunk stripped of images, textures and samplers (and references to them).
function withoutTextures(bytes) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const jsonLength = view.getUint32(12, true);
  const json = JSON.parse(new TextDecoder().decode(bytes.subarray(20, 20 + jsonLength)));
  delete json.images;
  delete json.textures;
  delete json.samplers;
  for (const material of json.materials ?? []) {
    const pbr = material.pbrMetallicRoughness ?? {};
    delete pbr.baseColorTexture;
    delete pbr.metallicRoughnessTexture;
    delete material.normalTexture;
    delete material.occlusionTexture;
    delete material.emissiveTexture;
    delete material.extensions;
  }
  let text = new TextEncoder().encode(JSON.stringify(json));
  const padded = new Uint8Array(Math.ceil(text.length / 4) * 4).fill(0x20);
  padded.set(text);
  const rest = bytes.subarray(20 + jsonLength);
  const out = new Uint8Array(20 + padded.length + rest.length);
  const outView = new DataView(out.buffer);
  outView.setUint32(0, 0x46546c67, true);
  outView.setUint32(4, 2, true);
  outView.setUint32(8, out.length, true);
  outView.setUint32(12, padded.length, true);
  outView.setUint32(16, 0x4e4f534a, true);
  out.set(padded, 20);
  out.set(rest, 20 + padded.length);
  return out.buffer;
}

try {
  const bytes = new Uint8Array(await readFile(file));
  const gltf = await new GLTFLoader().parseAsync(withoutTextures(bytes), '');
  const scene = gltf.scene;
  const clip = Number(clipText);
  if (clip >= 0) {
    const mixer = new THREE.AnimationMixer(scene);
    mixer.clipAction(gltf.animations[clip]).play();
    mixer.setTime(Number(timeText));
  }
  scene.updateMatrixWorld(true);
  const meshes = [];
  const v = new THREE.Vector3();
  scene.traverse((object) => {
    if (!object.isSkinnedMesh) return;
    object.skeleton.update();
    const count = object.geometry.attributes.position.count;
    const positions = new Array(3 * count);
    for (let i = 0; i < count; i++) {
      object.getVertexPosition(i, v); // skinned, in the mesh's space
      v.applyMatrix4(object.matrixWorld);
      positions[3 * i] = v.x;
      positions[3 * i + 1] = v.y;
      positions[3 * i + 2] = v.z;
    }
    const where = gltf.parser.associations.get(object) ?? {};
    meshes.push({ name: object.name, mesh: where.meshes ?? -1, primitive: where.primitives ?? -1, vertices: count,
                  positions });
  });
  process.stdout.write(JSON.stringify({ three: THREE.REVISION, meshes }) + '\n');
} catch (error) {
  console.error(`three_pose.mjs: ${file}: ${error}`);
  process.exit(2);
}
