// SPDX-License-Identifier: Apache-2.0
// BVH (Biovision Hierarchy) skeleton animation: WriteBvh for animation tools, ReadBvh to
// inspect files and to test the writer.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/euler.h"
#include "core/status.h"

namespace mocap {

// One joint of the hierarchy. Joints are listed parents first (parent < own index).
struct BvhJoint {
  std::string name;  // Unique; no white space or braces (animation tools key bones by name).
  int parent = -1;   // Index into the joint list, -1 for the root.
  // The joint's origin in its parent's frame at rest (mm); for the root, in the world.
  Eigen::Vector3d offset_mm = Eigen::Vector3d::Zero();
  // Rotation channel order (CHANNELS ... Zrotation Xrotation Yrotation is kZXY), naming the
  // file's axes: with BvhOptions::y_up the file's Y is our Z (see BvhOptions).
  EulerOrder order = EulerOrder::kZXY;
  // Xposition Yposition Zposition channels precede the rotations (usually the root only).
  bool has_position = false;
  // The End Site offset in this joint's frame (mm), giving a leaf its length; zero: none.
  Eigen::Vector3d end_site_mm = Eigen::Vector3d::Zero();
};

// One frame: per joint (same indexing as the joint list) its pose relative to its parent.
struct BvhPose {
  // The joint's origin in its parent's frame (the world for the root), mm. Only joints with
  // has_position are animated; for the others the writer ignores it and the reader fills in
  // offset_mm, so forward kinematics can always use it.
  std::vector<Eigen::Vector3d> translation_mm;
  // parent_from_joint: v_in_parent = translation_mm + parent_from_joint * v_in_joint.
  std::vector<Eigen::Quaterniond> parent_from_joint;
};

struct BvhMotion {
  double frame_time_s = 1.0 / 120.0;
  std::vector<BvhPose> frames;
};

struct BvhFile {
  std::vector<BvhJoint> joints;  // In the file's (depth-first) order.
  BvhMotion motion;
};

// How lengths and axes appear in the file; the reader must be given the options the file was
// written with (BVH stores neither).
struct BvhOptions {
  // Length unit of OFFSET and position values: "mm", "cm" or "m". BVH has no unit field;
  // MotionBuilder and Maya assume cm, Blender imports one file unit as one metre unless its
  // Scale option says otherwise.
  std::string units = "cm";
  // Animation tools (Blender, MotionBuilder, Maya) expect Y up. true: our Z-up world is
  // turned by -90 degrees about X, (x, y, z) -> (x, z, -y), as the TRC writer does: X stays,
  // the file's Y is our Z (up) and its Z our -Y. Offsets, positions and rotations are all
  // turned (a rotation R becomes C R C^T with C that change of axes), so every joint's
  // position in the file is C times its position in our world. The reader undoes it.
  bool y_up = true;

  Status Check() const;
};

// Forward kinematics of one frame: every joint's origin (mm) and orientation in the world of the
// pose (v_parent = translation_mm + parent_from_joint * v_joint, parents first). Vectors are
// resized; `world_from_joint` may be null.
void BvhForwardKinematics(const std::vector<BvhJoint>& joints, const BvhPose& pose,
                          std::vector<Eigen::Vector3d>* joint_mm,
                          std::vector<Eigen::Quaterniond>* world_from_joint = nullptr);

// Writes the hierarchy (ROOT / JOINT / End Site, tab-indented, depth first with children in
// list order) and one motion line per frame. Each joint's channels are Xposition Yposition
// Zposition (if has_position) then its three rotations in its order, in degrees. Rotations
// are decomposed with DecomposeRotation using the previous frame's angles as the hint, so
// curves are continuous (angles may leave (-180, 180]). A leaf without end_site_mm gets a
// zero End Site, as the format expects one under every leaf. Position channels hold the
// joint's translation itself (not added to OFFSET), as Blender and MotionBuilder read them;
// importers that add them to OFFSET agree when the root's offset is zero.
// Numbers are fixed-point (no exponents, which some importers do not read), to 1e-9 deg and
// 1e-8 mm. The file appears complete or not at all (core/atomic_file.h).
// Errors (naming the path and the joint or frame): bad options, no joints, an empty,
// duplicated or white-space name, a parent not before its child, a frame time that is not
// positive, a frame whose vectors do not match the joints, non-finite values, the path
// cannot be written.
Status WriteBvh(const std::string& path, const std::vector<BvhJoint>& joints,
                const BvhMotion& motion, const BvhOptions& options = {});

// Reads a BVH file: HIERARCHY, one or more ROOTs with nested JOINT and End Site blocks, OFFSET,
// CHANNELS (0 or 3 position channels, 0 or 3 distinct rotation channels, in any order and any
// case), then MOTION, "Frames: N", "Frame Time: T" and N lines of numbers. Joint names are the
// rest of their line. Lengths are converted to mm from `options.units` and axes back to our Z
// up frame when `options.y_up`. Errors read "<path>:<line>: <what>": a missing or unexpected
// keyword or brace, a channel set it cannot represent, a value that is not a number, a frame
// line whose number of values differs from the channel count, a frame count that differs from
// "Frames:", a missing MOTION section.
StatusOr<BvhFile> ReadBvh(const std::string& path, const BvhOptions& options = {});

}  // namespace mocap
