// SPDX-License-Identifier: Apache-2.0
// Imports a BVH file with three.js's BVHLoader, the importer of three.js-based animation tools,
// plays its clip frame by frame and prints every joint's world position as JSON:
//   {"frame_time": s, "frames": N, "joints": [{"name", "parent"}], "positions": [[[x, y, z], ...], ...]}
// in the file's own units and axes. End Sites are left out. Usage: node bvh_world_positions.mjs FILE
import { readFileSync } from 'node:fs';

import { AnimationMixer, LoopOnce, Vector3 } from 'three';
import { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';

const path = process.argv[2];
if (!path) {
  console.error('usage: node bvh_world_positions.mjs FILE.bvh');
  process.exit(2);
}
const text = readFileSync(path, 'utf8');
const frameTime = parseFloat(/Frame Time:\s*([0-9.eE+-]+)/.exec(text)[1]);
const frames = parseInt(/Frames:\s*([0-9]+)/.exec(text)[1], 10);
const { skeleton, clip } = new BVHLoader().parse(text);
const bones = skeleton.bones.filter((b) => b.name !== 'ENDSITE');
const joints = bones.map((b) => ({
  name: b.name,
  parent: b.parent && b.parent.isBone ? bones.indexOf(b.parent) : -1,
}));
const root = skeleton.bones[0];
const mixer = new AnimationMixer(root);
// Played once and held at the end, so that the last frame's time does not wrap to the first.
const action = mixer.clipAction(clip);
action.setLoop(LoopOnce, 1);
action.clampWhenFinished = true;
action.play();
const positions = [];
const v = new Vector3();
for (let k = 0; k < frames; ++k) {
  mixer.setTime(k * frameTime);
  root.updateMatrixWorld(true);
  positions.push(bones.map((b) => b.getWorldPosition(v).toArray()));
}
process.stdout.write(JSON.stringify({ frame_time: frameTime, frames, joints, positions }));
