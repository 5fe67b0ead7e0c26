// The fovea: a window of the head camera's image that follows the cup, at
// several times the head image's pixel density, so that a block and the
// place it is set down can be told apart to millimetres. At 96 px one head
// pixel spans 12-17 mm of the table (docs/results.md, "Why the aim is about
// 15 mm"); the fovea at zoom 4 spans 3-4 mm a pixel.
//
// Where it looks is a function of the measured joints alone: the cup's lip
// by forward kinematics (kinematics::Frame::kTool), moved one block along
// the cup axis, through the fixed head camera. So the simulator (which
// renders the window), the real arm (which crops it from the head camera's
// full-resolution frame) and the trainer (which projects its labels into
// it) cannot disagree, and no scene knowledge goes into where it looks.
#pragma once

#include "clap/common/types.h"
#include "clap/kinematics/z1_kinematics.h"
#include "clap/sim/camera_geometry.h"

namespace clap::sim {

// How far below the lip, along the cup axis, the fovea is centred: about a
// held block's bottom face, where it meets the stack or the pad.
inline constexpr double kFoveaLookAheadM = 0.06;

inline ImageWindow fovea_window(const JointVector& q, double zoom, const CameraPose& head = kHeadCameraPose) {
  const kinematics::Transform tool = kinematics::forward_kinematics(q, kinematics::Frame::kTool);
  const Vec3 axis = tool.axis_x();
  const std::array<double, 3> look{tool.position.x + kFoveaLookAheadM * axis.x,
                                   tool.position.y + kFoveaLookAheadM * axis.y,
                                   tool.position.z + kFoveaLookAheadM * axis.z};
  return window_around(camera_frame(head), look, zoom);
}

}  // namespace clap::sim
