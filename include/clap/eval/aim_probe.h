// Does a policy aim the press at the block, or where the cup already is?
//
// Open loop on demonstrations, a chunk's first sucking target lands a few
// millimetres from the demonstrated press (policy::add_suction_timing); closed
// loop the cup comes to rest 20-30 mm beside the block and presses there. A
// reversed demonstration's approach ends exactly over the press point, so the
// cup's own position predicts the press as well as the block does, and the
// two cannot be told apart on demonstration frames. The probe tells them apart
// in the simulator: it runs the scripted expert on a scene to `lead` frames
// before its first suction onset, then puts the arm there again and moved
// sideways by +-offset along x and y (same tool orientation, by inverse
// kinematics), lets it come to rest, and asks the policy for a chunk from each.
// Where each chunk first sucks is its planned press (forward kinematics of that
// step's joint targets), measured from the centre of the top face the expert
// pressed.
//
//   follow = (press_moved - press_unmoved) . offset / |offset|^2
//
// is 1 when the planned press moves with the arm (the policy presses below
// itself) and 0 when it stays on the block (it aims).
//
// With AimMove::kBlock the arm stays at the expert's hover and the pressed
// block is moved instead (teleported by +-offset, then let settle): the
// cameras see the block elsewhere while the joints read the same. The same
// ratio is then 1 when the press follows the block (the policy sees where it
// is and aims) and 0 when it stays below the cup (it does not see the move, or
// trusts the joints over it). Moving the cup moves both what the joints read
// and what the cameras see; moving the block, only the latter.
//
// AimPhase::kSetDown asks the same of the set-down: the expert runs to `lead`
// frames before its n-th release of a carried block (`set_down`; its hover
// over the slot), the arm is moved sideways there with the block still held
// and let come to rest, and the chunk's first releasing step is its planned
// let-go: where that step's joint targets put the held block's centre (held
// as it hangs at rest), measured from the centre of the slot the expert set it
// on. follow is then 1 when the let-go moves with the arm (it sets the block
// down below itself) and 0 when it stays on the slot (it aims).
//
// With AimMove::kSlot the arm and the held block stay at the expert's carry
// and the slot is moved instead: the pad (the scene is rebuilt with the pad
// shifted and the expert's actions replayed) for a slot of the first layer,
// or the block it rests on (teleported, then let settle) for one on a block.
// follow is then 1 when the let-go follows the slot (the policy sees where it
// is) and 0 when it stays where it was (it does not see the slot, or trusts
// the joints over it). Moving the cup moves both what the joints read and
// what the cameras see; moving the slot, only the latter.
//
// The first chunk is a plan, and a policy taught by correction patches may
// answer a move by planning its let-go later (a second on) with the carry
// only partly moved back, then re-plan. With closed_loop_s > 0 the set-down
// is not planned but run: from the moved carry the policy drives the arm
// through the runtime's chunk executor (`executor`, as clap eval runs it),
// and the let-go is where the held block's centre was on the tick before the
// executed command first released it, within closed_loop_s of the start.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "clap/common/types.h"
#include "clap/eval/trial.h"
#include "clap/robot/robot.h"
#include "clap/sim/scene_spec.h"
#include "clap/sim/sim_config.h"

namespace clap::eval {

enum class AimMove {
  kCup,    // the arm is moved beside its hover (follow 1: presses below itself)
  kBlock,  // the pressed block is moved beside it (follow 1: aims at the block)
  kSlot,   // set-down only: the slot is moved, the carry is not (follow 1: aims at the slot)
  // Set-down only: the pad and the block the slot rests on moved together
  // (for a slot on the pad, as kSlot). In every demonstration a bottom block
  // stands on its slot, so a let-go aimed at the pad and one aimed at the
  // block below agree there; kSlot moves the block alone, this keeps them
  // agreeing, and the two tell which the let-go follows.
  kStructure,
};
const char* to_string(AimMove move);
AimMove aim_move_from_string(const std::string& name);  // "cup", "block", "slot" or "structure"; throws std::invalid_argument

enum class AimPhase {
  kPress,    // the empty cup's press onto a block (the first suction onset)
  kSetDown,  // the carried block's let-go onto its slot (the first release of a held block)
};
const char* to_string(AimPhase phase);
AimPhase aim_phase_from_string(const std::string& name);  // "press" or "set-down"; throws std::invalid_argument

struct AimProbeSpec {
  sim::Task task = sim::Task::kP1;
  sim::Colours colours = sim::Colours::kMono;
  int scenes = 10;           // evaluation scenes (tasks::evaluation_scenes) from `seed`
  std::uint64_t seed = 0;
  AimPhase phase = AimPhase::kPress;
  int lead = 10;             // frames before the expert's first suction onset (set-down: its release)
  int set_down = 1;          // set-down: which of the expert's releases of a carried block (1 = the first)
  double offset_m = 0.015;   // the sideways move of the cup (or the block, or the slot)
  AimMove move = AimMove::kCup;  // kPress: kCup or kBlock; kSetDown: kCup or kSlot
  double settle_s = 0.2;     // at rest there (press: suction released; set-down: still held) before observing
  double move_s = 0.4;       // set-down: the move sideways, block held (the press's arm is put there at rest)
  sim::SimConfig sim;        // cameras as the policy reads them (image size, fovea)
  bool keep_views = false;   // keep each sample's camera images (AimProbeSample::views)
  double closed_loop_s = 0.0;  // set-down: > 0 runs the policy this long for its let-go (0: the first chunk's plan)
  runtime::ExecutorConfig executor;  // with closed_loop_s
};

// One hover the policy planned from: the expert's own (offset zero) or moved.
// Set-down: "face" reads "slot", "cup" the held block's centre, and the
// planned press the planned let-go of the block's centre; face_shift is where
// the slot's centre ended up from where the expert set the block on it.
struct AimProbeSample {
  int scene = 0;
  Vec3 offset;                 // the move of the cup (or the block) from the expert's scene (m, world)
  // Where the pressed face's centre ended up from where the expert pressed it
  // (m): zero when the cup was moved, about `offset` when the block was.
  Vec3 face_shift;
  Vec3 cup;                    // the lip centre it came to rest at, from the face centre (m)
  bool planned_press = false;  // some step of the chunk sucks (set-down: releases; closed loop: let go in time)
  int press_step = -1;         // the first that does (closed loop: the control tick, from 0)
  Vec3 press;                  // that step's lip target, from the face centre as it lies (m)
  // What the policy saw, when AimProbeSpec::keep_views: the head camera,
  // its fovea and the wrist camera (each empty where not rendered).
  robot::Image head, fovea, wrist;
  bool moved() const { return offset.x != 0 || offset.y != 0; }
};

struct AimProbeResult {
  std::vector<AimProbeSample> samples;
  int scenes_without_press = 0;  // the expert never sucked (set-down: let a carried block go `set_down`
                                 // times), or too early for `lead`
  int unreachable = 0;           // moved hovers the inverse kinematics could not reach,
                                 // or (kBlock) moves that would put the block into another,
                                 // or (set-down) hovers the block was lost from before the chunk,
                                 // or (kSlot) slot moves that pushed another block or did not take

  // Lateral distances (x, y) of the planned presses from the face centre, of
  // the unmoved (moved = false) or the moved hovers; metres.
  std::vector<double> press_lateral(bool moved) const;
  // The follow ratio of each moved hover whose scene's unmoved hover and
  // itself both planned a press: how far its press moved, in the world, along
  // what was moved, over the move.
  std::vector<double> follow() const;
};

// The policy comes from `provider` once per scene's robot (the scripted
// expert reads that robot; a learned policy ignores it) and is reset before
// each chunk. Throws std::invalid_argument for scenes < 1, lead < 1,
// set_down < 1, offset <= 0, a press probe that moves the slot, a set-down
// probe that moves the block, or closed_loop_s < 0 or set on a press probe.
AimProbeResult probe_aim(const PolicyProvider& provider, const AimProbeSpec& spec);

}  // namespace clap::eval
