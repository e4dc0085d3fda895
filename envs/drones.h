// Quadrotor drones: the linear discrete model of the paper's appendix (Pant et al.),
// state [vx, vy, vz, x, y, z] (velocity first), input [theta, phi, tau]:
//   s_{k+1} = A s_k + B u_k,  A = [[I3, 0], [0.2 I3, I3]],
//   B = [[diag(1.96, -1.96, 0.4)], [diag(0.196, -0.196, 0.04)]].
#pragma once

#include <Eigen/Core>

namespace stlgame::envs {

struct DroneModel {
  Eigen::Matrix<double, 6, 6> A;
  Eigen::Matrix<double, 6, 3> B;
  // The paper's matrices for step length dt (0.2 s in the paper): the velocity rows
  // integrate the inputs over dt, the position rows integrate velocity with dt.
  static DroneModel paper(double dt = 0.2);
};

}  // namespace stlgame::envs
