// SPDX-License-Identifier: Apache-2.0
// Tests of FrameSetAssembler on simulated rig streams with known truth: camera c's frame k is
// taken at k * period + offset_c + jitter, delivered with a random per-camera delay.
#include "acquisition/frame_set_assembler.h"

#include <algorithm>
#include <map>
#include <random>
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include "common/alloc_counter.h"

namespace mocap::acquisition {
namespace {

constexpr TimeNs kBaseNs = 1'700'000'000'000'000'000;  // PTP-like epoch nanoseconds.

struct Event {
  CameraId camera;
  FrameId frame_id;
  TimeNs device_timestamp_ns;
  double arrival_ns;  // Host order of delivery.
};

struct RigStream {
  int num_cameras = 4;
  int frames = 600;
  double true_fps = 120.0;
  std::vector<double> offsets_ns = {0.0, 250e3, -300e3, 120e3};
  double jitter_sigma_ns = 20e3;
  double max_delay_periods = 3.0;         // Per-frame delivery delay, uniform in [0, this).
  std::set<std::pair<int, int>> dropped;  // (camera, frame) never delivered.
  uint32_t seed = 1;
};

// The frames of every camera in delivery order; each camera's frames stay in order.
std::vector<Event> MakeEvents(const RigStream& rig) {
  std::mt19937 rng(rig.seed);
  std::normal_distribution<double> jitter(0.0, rig.jitter_sigma_ns);
  const double period = 1e9 / rig.true_fps;
  std::uniform_real_distribution<double> delay(0.0, rig.max_delay_periods * period);
  std::vector<Event> events;
  for (int c = 0; c < rig.num_cameras; ++c) {
    double last_arrival = 0.0;
    for (int k = 0; k < rig.frames; ++k) {
      const double t = k * period + rig.offsets_ns[static_cast<size_t>(c)] + jitter(rng);
      last_arrival = std::max(last_arrival, t + delay(rng));
      if (rig.dropped.count({c, k})) continue;
      events.push_back({c, k, kBaseNs + std::llround(t), last_arrival});
    }
  }
  std::stable_sort(events.begin(), events.end(),
                   [](const Event& a, const Event& b) { return a.arrival_ns < b.arrival_ns; });
  return events;
}

// Each frame carries one centroid that names its camera and frame, so grouping is checkable.
std::vector<Centroid> Tag(CameraId camera, FrameId frame_id) {
  Centroid centroid;
  centroid.x_px = camera;
  centroid.y_px = static_cast<double>(frame_id);
  return {centroid};
}

std::vector<FrameSet2D> Drain(FrameSetAssembler& assembler) {
  std::vector<FrameSet2D> sets;
  FrameSet2D set;
  while (assembler.Next(0, &set)) sets.push_back(set);
  return sets;
}

std::vector<FrameSet2D> RunSingleThreaded(const RigStream& rig, AssemblerOptions options) {
  FrameSetAssembler assembler(options);
  std::vector<FrameSet2D> sets;
  for (const Event& e : MakeEvents(rig)) {
    assembler.Add(e.camera, e.frame_id, e.device_timestamp_ns, Tag(e.camera, e.frame_id));
    for (FrameSet2D& set : Drain(assembler)) sets.push_back(std::move(set));
  }
  for (int c = 0; c < rig.num_cameras; ++c) assembler.EndOfStream(c);
  for (FrameSet2D& set : Drain(assembler)) sets.push_back(std::move(set));
  EXPECT_TRUE(assembler.Done());
  return sets;
}

AssemblerOptions Options(int num_cameras, double fps = 120.0) {
  AssemblerOptions options;
  options.num_cameras = num_cameras;
  options.fps = fps;
  return options;
}

// Every set has the truth's index, and camera c is present exactly when its frame was not
// dropped, with the right frame, timestamp and centroids.
void ExpectMatchesTruth(const RigStream& rig, const std::vector<FrameSet2D>& sets) {
  ASSERT_EQ(static_cast<int>(sets.size()), rig.frames);
  for (int k = 0; k < rig.frames; ++k) {
    const FrameSet2D& set = sets[static_cast<size_t>(k)];
    ASSERT_EQ(set.index, k);
    ASSERT_EQ(static_cast<int>(set.cameras.size()), rig.num_cameras);
    for (int c = 0; c < rig.num_cameras; ++c) {
      const CameraCentroids& entry = set.cameras[static_cast<size_t>(c)];
      const bool dropped = rig.dropped.count({c, k}) > 0;
      ASSERT_EQ(entry.present, !dropped) << "set " << k << " camera " << c;
      if (dropped) continue;
      EXPECT_EQ(entry.frame_id, k);
      ASSERT_EQ(entry.centroids.size(), 1u);
      EXPECT_EQ(entry.centroids[0].x_px, c);
      EXPECT_EQ(entry.centroids[0].y_px, k);
    }
  }
}

TEST(Assembler, OffsetsAndJitterGiveCompleteSets) {
  RigStream rig;
  const std::vector<Event> events = MakeEvents(rig);
  const std::vector<FrameSet2D> sets = RunSingleThreaded(rig, Options(4));
  ExpectMatchesTruth(rig, sets);
  // Rig time follows the reference camera (the first one delivered) within the jitter.
  const double reference_offset = rig.offsets_ns[static_cast<size_t>(events.front().camera)];
  const double period = 1e9 / rig.true_fps;
  for (const FrameSet2D& set : sets) {
    const double truth = static_cast<double>(kBaseNs) + set.index * period + reference_offset;
    EXPECT_NEAR(static_cast<double>(set.rig_time_ns), truth, 60e3) << set.index;
  }
}

TEST(Assembler, LearnsCameraOffsetsAndCountsCompleteSets) {
  RigStream rig;
  FrameSetAssembler assembler(Options(4));
  const std::vector<Event> events = MakeEvents(rig);
  for (const Event& e : events) {
    assembler.Add(e.camera, e.frame_id, e.device_timestamp_ns, Tag(e.camera, e.frame_id));
  }
  for (int c = 0; c < 4; ++c) assembler.EndOfStream(c);
  const AssemblerStats stats = assembler.stats();
  EXPECT_EQ(stats.sets_complete, rig.frames);
  EXPECT_EQ(stats.sets_incomplete, 0);
  const double reference_offset = rig.offsets_ns[static_cast<size_t>(events.front().camera)];
  for (int c = 0; c < 4; ++c) {
    const CameraAssemblyStats& camera = stats.cameras[static_cast<size_t>(c)];
    EXPECT_EQ(camera.frames_received, rig.frames);
    EXPECT_EQ(camera.missing + camera.late + camera.duplicates + camera.rejected, 0);
    if (c != events.front().camera) {
      EXPECT_NEAR(camera.offset_ns, rig.offsets_ns[static_cast<size_t>(c)] - reference_offset,
                  25e3);
    }
  }
}

TEST(Assembler, OffsetsUpToFortyPercentOfThePeriodAreLearned) {
  // Timestamps can only tell slots apart when any two cameras differ by less than half a
  // period; here they differ by up to 0.4 period.
  RigStream rig;
  const double period = 1e9 / 120.0;
  rig.offsets_ns = {0.0, 0.4 * period, 0.15 * period, 0.3 * period};
  ExpectMatchesTruth(rig, RunSingleThreaded(rig, Options(4)));
}

TEST(Assembler, RateOffNominalDoesNotDrift) {
  RigStream rig;
  rig.true_fps = 120.0 * 1.004;  // 0.4 % fast: 33 us per frame, a whole period in 250 frames.
  rig.frames = 3000;
  FrameSetAssembler assembler(Options(4, 120.0));
  for (const Event& e : MakeEvents(rig)) {
    assembler.Add(e.camera, e.frame_id, e.device_timestamp_ns, Tag(e.camera, e.frame_id));
  }
  for (int c = 0; c < 4; ++c) assembler.EndOfStream(c);
  const std::vector<FrameSet2D> sets = Drain(assembler);
  ExpectMatchesTruth(rig, sets);
  const AssemblerStats stats = assembler.stats();
  EXPECT_EQ(stats.sets_complete, rig.frames);
  EXPECT_NEAR(stats.period_ns, 1e9 / rig.true_fps, 1e-4 * 1e9 / rig.true_fps);
}

TEST(Assembler, DroppedFramesAreExactlyTheAbsentOnes) {
  RigStream rig;
  rig.frames = 800;
  std::mt19937 rng(99);
  std::bernoulli_distribution drop(0.05);
  for (int c = 0; c < rig.num_cameras; ++c) {
    for (int k = 1; k < rig.frames - 1; ++k) {
      if (drop(rng)) rig.dropped.insert({c, k});
    }
  }
  for (int c = 0; c < rig.num_cameras; ++c) rig.dropped.insert({c, 300});  // A rig-wide drop.
  FrameSetAssembler assembler(Options(4));
  for (const Event& e : MakeEvents(rig)) {
    assembler.Add(e.camera, e.frame_id, e.device_timestamp_ns, Tag(e.camera, e.frame_id));
  }
  for (int c = 0; c < rig.num_cameras; ++c) assembler.EndOfStream(c);
  ExpectMatchesTruth(rig, Drain(assembler));
  const AssemblerStats stats = assembler.stats();
  for (int c = 0; c < rig.num_cameras; ++c) {
    int64_t dropped = 0;
    for (const auto& [camera, frame] : rig.dropped) dropped += camera == c ? 1 : 0;
    EXPECT_EQ(stats.cameras[static_cast<size_t>(c)].missing, dropped) << "camera " << c;
    EXPECT_EQ(stats.cameras[static_cast<size_t>(c)].late, 0);
  }
  std::set<int> incomplete;
  for (const auto& [camera, frame] : rig.dropped) incomplete.insert(frame);
  EXPECT_EQ(stats.sets_incomplete, static_cast<int64_t>(incomplete.size()));
  EXPECT_EQ(stats.sets_complete, rig.frames - static_cast<int64_t>(incomplete.size()));
}

TEST(Assembler, DeadCameraDoesNotHoldBackTheOthers) {
  // Camera 2 dies after frame 10 without saying so; frames arrive in real-time order.
  RigStream rig;
  rig.frames = 200;
  rig.max_delay_periods = 0.5;
  for (int k = 11; k < rig.frames; ++k) rig.dropped.insert({2, k});
  AssemblerOptions options = Options(4);
  FrameSetAssembler assembler(options);
  std::vector<FrameSet2D> sets;
  for (const Event& e : MakeEvents(rig)) {
    assembler.Add(e.camera, e.frame_id, e.device_timestamp_ns, Tag(e.camera, e.frame_id));
    for (FrameSet2D& set : Drain(assembler)) sets.push_back(std::move(set));
    // Prompt: nothing waits more than max_pending_sets frames (plus the delivery delay).
    EXPECT_GE(static_cast<int64_t>(sets.size()), e.frame_id - options.max_pending_sets - 1);
  }
  EXPECT_GE(static_cast<int>(sets.size()), rig.frames - options.max_pending_sets - 1);
  // Once the camera is declared ended, the rest comes at once.
  assembler.EndOfStream(2);
  for (FrameSet2D& set : Drain(assembler)) sets.push_back(std::move(set));
  EXPECT_EQ(static_cast<int>(sets.size()), rig.frames);
  for (int c : {0, 1, 3}) assembler.EndOfStream(c);
  for (FrameSet2D& set : Drain(assembler)) sets.push_back(std::move(set));
  ExpectMatchesTruth(rig, sets);
  EXPECT_TRUE(assembler.Done());
}

TEST(Assembler, RigTimeStaysContinuousWhenTheReferenceEnds) {
  RigStream rig;
  rig.frames = 300;
  std::vector<Event> events = MakeEvents(rig);
  const CameraId reference = events.front().camera;  // The first camera delivered.
  FrameSetAssembler assembler(Options(4));
  std::vector<FrameSet2D> sets;
  for (const Event& e : events) {
    if (e.camera == reference && e.frame_id > 10) continue;
    assembler.Add(e.camera, e.frame_id, e.device_timestamp_ns, Tag(e.camera, e.frame_id));
    if (e.camera == reference && e.frame_id == 10) assembler.EndOfStream(reference);
    for (FrameSet2D& set : Drain(assembler)) sets.push_back(std::move(set));
  }
  for (int c = 0; c < 4; ++c) assembler.EndOfStream(c);
  for (FrameSet2D& set : Drain(assembler)) sets.push_back(std::move(set));
  ASSERT_EQ(static_cast<int>(sets.size()), rig.frames);
  const double period = 1e9 / rig.true_fps;
  for (size_t k = 1; k < sets.size(); ++k) {
    EXPECT_NEAR(static_cast<double>(sets[k].rig_time_ns - sets[k - 1].rig_time_ns), period, 30e3)
        << "set " << k;
    EXPECT_EQ(sets[k].cameras[static_cast<size_t>(reference)].present, k <= 10);
  }
  EXPECT_EQ(assembler.stats().sets_complete, 11);
}

TEST(Assembler, EndedCameraReleasesSetsImmediately) {
  FrameSetAssembler assembler(Options(2));
  const double period = 1e9 / 120.0;
  FrameSet2D set;
  for (int k = 0; k < 3; ++k) {
    assembler.Add(0, k, kBaseNs + std::llround(k * period), Tag(0, k));
    assembler.Add(1, k, kBaseNs + std::llround(k * period) + 1000, Tag(1, k));
  }
  assembler.EndOfStream(1);
  assembler.Add(0, 3, kBaseNs + std::llround(3 * period), Tag(0, 3));
  int emitted = 0;
  while (assembler.Next(0, &set)) {
    EXPECT_EQ(set.index, emitted);
    EXPECT_EQ(set.cameras[1].present, emitted < 3);
    ++emitted;
  }
  EXPECT_EQ(emitted, 4);  // Set 3 did not wait for the ended camera.
  EXPECT_FALSE(assembler.Done());
  EXPECT_EQ(assembler.stats().cameras[1].missing, 0);  // Absence after the end is not a drop.
  assembler.EndOfStream(0);
  EXPECT_FALSE(assembler.Next(0, &set));
  EXPECT_TRUE(assembler.Done());
}

TEST(Assembler, LateFrameIsCountedAndDiscarded) {
  // Camera 1's frame 20 is delivered only after its frame 30.
  RigStream rig;
  rig.frames = 60;
  rig.max_delay_periods = 0.0;
  std::vector<Event> events = MakeEvents(rig);
  const auto late = std::find_if(events.begin(), events.end(),
                                 [](const Event& e) { return e.camera == 1 && e.frame_id == 20; });
  ASSERT_NE(late, events.end());
  const Event late_event = *late;
  events.erase(late);
  const auto after = std::find_if(events.begin(), events.end(),
                                  [](const Event& e) { return e.camera == 1 && e.frame_id == 30; });
  events.insert(after + 1, late_event);

  FrameSetAssembler assembler(Options(4));
  for (const Event& e : events) {
    assembler.Add(e.camera, e.frame_id, e.device_timestamp_ns, Tag(e.camera, e.frame_id));
  }
  for (int c = 0; c < 4; ++c) assembler.EndOfStream(c);
  rig.dropped.insert({1, 20});  // As far as the sets are concerned it never came.
  ExpectMatchesTruth(rig, Drain(assembler));
  const AssemblerStats stats = assembler.stats();
  EXPECT_EQ(stats.cameras[1].late, 1);
  EXPECT_EQ(stats.cameras[1].missing, 1);
  EXPECT_EQ(stats.cameras[1].frames_received, 60);
  EXPECT_EQ(stats.sets_incomplete, 1);
}

TEST(Assembler, DuplicateFrameIsCountedOnce) {
  FrameSetAssembler assembler(Options(2));
  const double period = 1e9 / 120.0;
  for (int k = 0; k < 10; ++k) {
    const TimeNs t = kBaseNs + std::llround(k * period);
    assembler.Add(0, k, t, Tag(0, k));
    if (k == 5) assembler.Add(0, k, t, Tag(0, 99));  // Re-sent frame.
    assembler.Add(1, k, t + 5000, Tag(1, k));
  }
  assembler.EndOfStream(0);
  assembler.EndOfStream(1);
  const std::vector<FrameSet2D> sets = Drain(assembler);
  ASSERT_EQ(sets.size(), 10u);
  EXPECT_EQ(sets[5].cameras[0].centroids[0].y_px, 5.0);  // The first copy is kept.
  EXPECT_EQ(assembler.stats().cameras[0].duplicates, 1);
  EXPECT_EQ(assembler.stats().sets_complete, 10);
}

TEST(Assembler, OffGridAndOutOfRangeFramesAreRejected) {
  FrameSetAssembler assembler(Options(1));
  const double period = 1e9 / 120.0;
  for (int k = 0; k < 5; ++k) assembler.Add(0, k, kBaseNs + std::llround(k * period), Tag(0, k));
  // Halfway between two slots: cannot be assigned.
  assembler.Add(0, 5, kBaseNs + std::llround(5.47 * period), Tag(0, 5));
  // A timestamp glitch an hour ahead.
  assembler.Add(0, 6, kBaseNs + std::llround(432000.0 * period), Tag(0, 6));
  assembler.Add(0, 7, kBaseNs + std::llround(7 * period), Tag(0, 7));
  assembler.EndOfStream(0);
  const std::vector<FrameSet2D> sets = Drain(assembler);
  ASSERT_EQ(sets.size(), 8u);
  EXPECT_FALSE(sets[5].cameras[0].present);
  EXPECT_FALSE(sets[6].cameras[0].present);
  EXPECT_TRUE(sets[7].cameras[0].present);
  EXPECT_EQ(assembler.stats().cameras[0].rejected, 2);
}

TEST(Assembler, MultiThreadedProducersGiveTheSameSets) {
  RigStream rig;
  rig.frames = 1500;
  std::mt19937 rng(5);
  std::bernoulli_distribution drop(0.03);
  for (int c = 0; c < rig.num_cameras; ++c) {
    for (int k = 1; k < rig.frames - 1; ++k) {
      if (drop(rng)) rig.dropped.insert({c, k});
    }
  }
  AssemblerOptions options = Options(4);
  options.max_pending_sets = 0;  // Wait for every live camera: scheduling cannot make sets late.
  const std::vector<FrameSet2D> expected = RunSingleThreaded(rig, options);
  ExpectMatchesTruth(rig, expected);

  const std::vector<Event> events = MakeEvents(rig);
  FrameSetAssembler assembler(options);
  std::vector<std::thread> producers;
  for (int c = 0; c < rig.num_cameras; ++c) {
    producers.emplace_back([&assembler, &events, c] {
      for (const Event& e : events) {
        if (e.camera != c) continue;
        assembler.Add(c, e.frame_id, e.device_timestamp_ns, Tag(c, e.frame_id));
        if (e.frame_id % 97 == 0) std::this_thread::yield();
      }
      assembler.EndOfStream(c);
    });
  }
  std::vector<FrameSet2D> sets;
  FrameSet2D set;
  while (!assembler.Done()) {
    if (assembler.Next(100'000'000, &set)) sets.push_back(set);
  }
  for (std::thread& producer : producers) producer.join();
  ExpectMatchesTruth(rig, sets);
  ASSERT_EQ(sets.size(), expected.size());
  for (size_t k = 0; k < sets.size(); ++k) {
    EXPECT_EQ(sets[k].NumPresent(), expected[k].NumPresent());
  }
}

TEST(Assembler, CamerasProcessedOneAfterAnotherStillGroup) {
  // Offline extreme: each camera's whole take is added before the next camera's, at a rate
  // a little off nominal.
  RigStream rig;
  rig.frames = 3000;
  rig.true_fps = 120.0 * 0.997;
  std::mt19937 rng(8);
  std::bernoulli_distribution drop(0.02);
  for (int c = 0; c < rig.num_cameras; ++c) {
    for (int k = 1; k < rig.frames - 1; ++k) {
      if (drop(rng)) rig.dropped.insert({c, k});
    }
  }
  std::vector<Event> events = MakeEvents(rig);
  std::stable_sort(events.begin(), events.end(),
                   [](const Event& a, const Event& b) { return a.camera < b.camera; });
  AssemblerOptions options = Options(4);
  options.max_pending_sets = 0;
  FrameSetAssembler assembler(options);
  for (const Event& e : events) {
    assembler.Add(e.camera, e.frame_id, e.device_timestamp_ns, Tag(e.camera, e.frame_id));
  }
  for (int c = 0; c < rig.num_cameras; ++c) assembler.EndOfStream(c);
  ExpectMatchesTruth(rig, Drain(assembler));
  const AssemblerStats stats = assembler.stats();
  for (const CameraAssemblyStats& camera : stats.cameras) {
    EXPECT_EQ(camera.late + camera.rejected + camera.duplicates, 0);
    EXPECT_NEAR(camera.period_ns, 1e9 / rig.true_fps, 2e-4 * 1e9 / rig.true_fps);
  }
}

constexpr TimeNs kSecondNs = 1'000'000'000;

// Feeds the events in delivery order, draining after each one as a live consumer does, then
// ends every camera. Camera `camera_without_ids` reports frame id 0 for every frame (a device
// without a frame counter); the centroid tags still carry the true frame number.
std::vector<FrameSet2D> FeedLive(const std::vector<Event>& events, AssemblerOptions options,
                                 AssemblerStats* stats, CameraId camera_without_ids = -1) {
  FrameSetAssembler assembler(options);
  std::vector<FrameSet2D> sets;
  for (const Event& e : events) {
    const FrameId reported_id = e.camera == camera_without_ids ? 0 : e.frame_id;
    assembler.Add(e.camera, reported_id, e.device_timestamp_ns, Tag(e.camera, e.frame_id));
    for (FrameSet2D& set : Drain(assembler)) sets.push_back(std::move(set));
  }
  for (int c = 0; c < options.num_cameras; ++c) assembler.EndOfStream(c);
  for (FrameSet2D& set : Drain(assembler)) sets.push_back(std::move(set));
  EXPECT_TRUE(assembler.Done());
  *stats = assembler.stats();
  return sets;
}

RigStream ThreeCameraTake() {
  RigStream rig;
  rig.num_cameras = 3;
  rig.frames = 2000;
  rig.offsets_ns = {0.0, 250e3, -300e3};
  return rig;
}

// Consecutive sets are one period apart in rig time (jitter and the re-lock allowed for).
void ExpectContinuousRigTime(const std::vector<FrameSet2D>& sets, double period_ns) {
  for (size_t k = 1; k < sets.size(); ++k) {
    EXPECT_NEAR(static_cast<double>(sets[k].rig_time_ns - sets[k - 1].rig_time_ns), period_ns,
                100e3)
        << "set " << k;
  }
}

TEST(Assembler, GlitchedTimestampCostsOnlyThatFrame) {
  // One frame of camera 1 carries a timestamp 30 s (3600 periods, on its grid) ahead.
  for (const int max_pending_sets : {8, 0}) {
    SCOPED_TRACE("max_pending_sets " + std::to_string(max_pending_sets));
    RigStream rig = ThreeCameraTake();
    std::vector<Event> events = MakeEvents(rig);
    for (Event& e : events) {
      if (e.camera == 1 && e.frame_id == 100) {
        e.device_timestamp_ns += 30 * kSecondNs;
      }
    }
    AssemblerOptions options = Options(3);
    options.max_pending_sets = max_pending_sets;
    AssemblerStats stats;
    const std::vector<FrameSet2D> sets = FeedLive(events, options, &stats);
    rig.dropped.insert({1, 100});  // The glitched frame cannot be placed; nothing else is lost.
    ExpectMatchesTruth(rig, sets);
    EXPECT_EQ(stats.sets_incomplete, 1);
    EXPECT_EQ(stats.sets_complete, rig.frames - 1);
    EXPECT_EQ(stats.cameras[1].rejected, 1);
    EXPECT_EQ(stats.cameras[1].missing, 1);
    EXPECT_EQ(stats.cameras[1].relocks, 0);  // The grid never moved.
    for (const CameraAssemblyStats& camera : stats.cameras) {
      EXPECT_EQ(camera.late, 0);
    }
    ExpectContinuousRigTime(sets, 1e9 / rig.true_fps);
  }
}

TEST(Assembler, PermanentClockStepIsRelockedAfterAFewFrames) {
  // From frame 100 on, one camera's clock reads 30 s more (a clock step, not a glitch): the
  // camera is back in the right sets a few frames later, and no other frame is lost. Each
  // camera in turn, so the reference camera (rig time) is stepped too.
  constexpr int kStepFrame = 100;
  constexpr int kMaxLostFrames = 4;
  for (const int max_pending_sets : {8, 0}) {
    for (CameraId stepped = 0; stepped < 3; ++stepped) {
      SCOPED_TRACE("max_pending_sets " + std::to_string(max_pending_sets) + ", camera " +
                   std::to_string(stepped));
      RigStream rig = ThreeCameraTake();
      std::vector<Event> events = MakeEvents(rig);
      for (Event& e : events) {
        if (e.camera == stepped && e.frame_id >= kStepFrame)
          e.device_timestamp_ns += 30 * kSecondNs;
      }
      AssemblerOptions options = Options(3);
      options.max_pending_sets = max_pending_sets;
      AssemblerStats stats;
      const std::vector<FrameSet2D> sets = FeedLive(events, options, &stats);
      ASSERT_EQ(static_cast<int>(sets.size()), rig.frames);
      for (int k = 0; k < rig.frames; ++k) {
        const FrameSet2D& set = sets[static_cast<size_t>(k)];
        ASSERT_EQ(set.index, k);
        for (int c = 0; c < 3; ++c) {
          const CameraCentroids& entry = set.cameras[static_cast<size_t>(c)];
          const bool may_be_lost =
              c == stepped && k >= kStepFrame && k < kStepFrame + kMaxLostFrames;
          if (!may_be_lost) {
            ASSERT_TRUE(entry.present) << "set " << k << " camera " << c;
          }
          if (!entry.present) continue;
          EXPECT_EQ(entry.frame_id, k);
          ASSERT_EQ(entry.centroids.size(), 1u);
          EXPECT_EQ(entry.centroids[0].y_px, k);
        }
      }
      EXPECT_LE(stats.sets_incomplete, kMaxLostFrames);
      EXPECT_EQ(stats.cameras[static_cast<size_t>(stepped)].relocks, 1);
      for (const CameraAssemblyStats& camera : stats.cameras) {
        EXPECT_EQ(camera.late, 0);
      }
      ExpectContinuousRigTime(sets, 1e9 / rig.true_fps);
    }
  }
}

TEST(Assembler, RigWideClockStepKeepsSetsFlowing) {
  // Every camera's clock steps 30 s at frame 100 (the grandmaster clock was re-set).
  constexpr int kMaxLostFrames = 4;
  RigStream rig = ThreeCameraTake();
  std::vector<Event> events = MakeEvents(rig);
  for (Event& e : events) {
    if (e.frame_id >= 100) e.device_timestamp_ns += 30 * kSecondNs;
  }
  AssemblerStats stats;
  const std::vector<FrameSet2D> sets = FeedLive(events, Options(3), &stats);
  ASSERT_EQ(static_cast<int>(sets.size()), rig.frames);
  for (int k = 0; k < rig.frames; ++k) {
    const FrameSet2D& set = sets[static_cast<size_t>(k)];
    ASSERT_EQ(set.index, k);
    if (k < 100 || k >= 100 + kMaxLostFrames) {
      ASSERT_EQ(set.NumPresent(), 3) << "set " << k;
    }
    for (const CameraCentroids& entry : set.cameras) {
      if (entry.present) {
        EXPECT_EQ(entry.frame_id, k);
      }
    }
  }
  for (const CameraAssemblyStats& camera : stats.cameras) {
    EXPECT_LE(camera.missing, kMaxLostFrames);
    EXPECT_EQ(camera.late, 0);
  }
  ExpectContinuousRigTime(sets, 1e9 / rig.true_fps);
}

TEST(Assembler, LongDeviceDropIsAcceptedAtOnce) {
  // Camera 1 loses 30 frames in a row; its frame ids show the gap, so the first frame after
  // it is placed at once (a stall, not a glitch).
  RigStream rig = ThreeCameraTake();
  for (int k = 500; k < 530; ++k) rig.dropped.insert({1, k});
  AssemblerStats stats;
  ExpectMatchesTruth(rig, FeedLive(MakeEvents(rig), Options(3), &stats));
  EXPECT_EQ(stats.cameras[1].missing, 30);
  EXPECT_EQ(stats.cameras[1].rejected, 0);
  EXPECT_EQ(stats.sets_incomplete, 30);
}

TEST(Assembler, LongDropWithoutFrameIdsRelocksOnTheRigGrid) {
  // The same stall from a camera without frame ids: after a few frames it is re-aligned with
  // the other cameras by timestamp, in the right sets.
  constexpr int kMaxExtraLost = 4;
  RigStream rig = ThreeCameraTake();
  for (int k = 500; k < 530; ++k) rig.dropped.insert({1, k});
  AssemblerStats stats;
  const std::vector<FrameSet2D> sets = FeedLive(MakeEvents(rig), Options(3), &stats, 1);
  ASSERT_EQ(static_cast<int>(sets.size()), rig.frames);
  for (int k = 0; k < rig.frames; ++k) {
    const FrameSet2D& set = sets[static_cast<size_t>(k)];
    ASSERT_EQ(set.index, k);
    const CameraCentroids& entry = set.cameras[1];
    const bool may_be_absent = k >= 500 && k < 530 + kMaxExtraLost;
    if (!may_be_absent) {
      ASSERT_TRUE(entry.present) << "set " << k;
    }
    if (entry.present) {
      ASSERT_EQ(entry.centroids.size(), 1u);
      EXPECT_EQ(entry.centroids[0].y_px, k) << "camera 1 frame in the wrong set";
    }
    EXPECT_TRUE(set.cameras[0].present && set.cameras[2].present) << "set " << k;
  }
  EXPECT_LE(stats.cameras[1].missing, 30 + kMaxExtraLost);
  EXPECT_EQ(stats.cameras[1].late, 0);
}

TEST(Assembler, SteadyStateDoesNotAllocate) {
  FrameSetAssembler assembler(Options(3));
  const double period = 1e9 / 120.0;
  std::vector<Centroid> centroids(20);
  FrameSet2D set;
  auto feed = [&](int k) {
    for (int c = 0; c < 3; ++c) {
      assembler.Add(c, k, kBaseNs + std::llround(k * period) + c * 10'000, centroids);
    }
  };
  int k = 0;
  for (; k < 200; ++k) {
    feed(k);
    while (assembler.Next(0, &set)) {
    }
  }
  alloc_test::AllocationCounter allocations;
  for (; k < 400; ++k) {
    feed(k);
    while (assembler.Next(0, &set)) {
    }
  }
  EXPECT_EQ(allocations.Stop(), 0);
  EXPECT_EQ(set.index, 399);
}

TEST(Assembler, NextTimesOutWhileWaiting) {
  FrameSetAssembler assembler(Options(2));
  assembler.Add(0, 0, kBaseNs, Tag(0, 0));
  FrameSet2D set;
  const auto start = std::chrono::steady_clock::now();
  EXPECT_FALSE(assembler.Next(20'000'000, &set));  // Camera 1 may still deliver slot 0.
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(19));
  EXPECT_FALSE(assembler.Done());
}

TEST(AssemblerOptions, CheckNamesTheField) {
  EXPECT_TRUE(Options(8).Check().ok());
  EXPECT_NE(Options(0).Check().message().find("'num_cameras'"), std::string::npos);
  EXPECT_NE(Options(65).Check().message().find("'num_cameras'"), std::string::npos);
  EXPECT_NE(Options(2, -1).Check().message().find("'fps'"), std::string::npos);
  AssemblerOptions options = Options(2);
  options.tolerance_fraction = 0.7;
  EXPECT_NE(options.Check().message().find("'tolerance_fraction'"), std::string::npos);
  options = Options(2);
  options.max_pending_sets = -1;
  EXPECT_NE(options.Check().message().find("'max_pending_sets'"), std::string::npos);
}

}  // namespace
}  // namespace mocap::acquisition
