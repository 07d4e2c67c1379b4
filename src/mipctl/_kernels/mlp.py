"""The learned policy ``"rl"`` as kernels: its observation (the Gymnasium task's own,
:func:`mipctl._kernels.task.observation`), its network and its law.

The network is a multilayer perceptron of two hidden layers of :data:`N_H` = 32 ``tanh`` units:
``a = W3 · tanh(W2 · tanh(W1 · (s ⊙ o) + b1) + b2) + b3`` with ``o`` the observation (8), ``s``
the input scale (8), the action ``a`` (2) clipped to ±1 and the torques ``τ = τ_max · a``, as the
environment applies an action.  Its weights are one vector ``W`` (:data:`N_W` numbers, layout
below: the input scale, then each unit's bias followed by its input weights, unit after unit),
filled by :mod:`mipctl.controllers.rl` from the ``.npz`` file of the policy.  The units are
written out (a scalar per unit, no list local) so that the compiled loop keeps every lane's
network in registers and vectorises it over trajectories.

Layout of the law's ``C``: goal (x_d, y_d, θ_d), its heading's (cos, sin), ``τ_max`` [N m]
(the torque of action ±1), the arena [m] (the observation's bound on the position).
"""

from __future__ import annotations

import numpy as np

from .task import observation

#: the network: inputs, hidden units per layer, outputs
N_IN, N_H, N_OUT = 8, 32, 2
#: offsets in W: the input scale, layer 1 (N_H units of 1 + N_IN), layer 2 (N_H of 1 + N_H),
#: the output layer (N_OUT of 1 + N_H); N_W the length of W
W_SCALE, W_L1 = 0, 8
W_L2 = W_L1 + N_H * (1 + N_IN)
W_L3 = W_L2 + N_H * (1 + N_H)
N_W = W_L3 + N_OUT * (1 + N_H)
#: layout of the "rl" law's C (the goal's slots first: :data:`mipctl._kernels.laws.GOAL_SLOTS`)
RL_GOAL, RL_TRIG, RL_TAU, RL_ARENA, RL_N = 0, 3, 5, 6, 7


def unit8(W, k, a0, a1, a2, a3, a4, a5, a6, a7):
    """A unit's pre-activation on 8 inputs: ``W[k] + Σ_j W[k + 1 + j] a_j``."""
    return (W[k] + W[k + 1] * a0 + W[k + 2] * a1 + W[k + 3] * a2 + W[k + 4] * a3 + W[k + 5] * a4
            + W[k + 6] * a5 + W[k + 7] * a6 + W[k + 8] * a7)


def unit32(W, k, h0, h1, h2, h3, h4, h5, h6, h7, h8, h9, h10, h11, h12, h13, h14, h15, h16, h17, h18, h19, h20, h21,
           h22, h23, h24, h25, h26, h27, h28, h29, h30, h31):
    """A unit's pre-activation on 32 inputs: ``W[k] + Σ_j W[k + 1 + j] h_j``."""
    return (W[k] + W[k + 1] * h0 + W[k + 2] * h1 + W[k + 3] * h2 + W[k + 4] * h3 + W[k + 5] * h4 + W[k + 6] * h5
            + W[k + 7] * h6 + W[k + 8] * h7 + W[k + 9] * h8 + W[k + 10] * h9 + W[k + 11] * h10 + W[k + 12] * h11
            + W[k + 13] * h12 + W[k + 14] * h13 + W[k + 15] * h14 + W[k + 16] * h15 + W[k + 17] * h16
            + W[k + 18] * h17 + W[k + 19] * h18 + W[k + 20] * h19 + W[k + 21] * h20 + W[k + 22] * h21
            + W[k + 23] * h22 + W[k + 24] * h23 + W[k + 25] * h24 + W[k + 26] * h25 + W[k + 27] * h26
            + W[k + 28] * h27 + W[k + 29] * h28 + W[k + 30] * h29 + W[k + 31] * h30 + W[k + 32] * h31)


def layer1(W, x0, x1, x2, x3, x4, x5, x6, x7):
    """The first hidden layer: tanh(W1 · x + b1) of the scaled observation x (8)."""
    g0 = np.tanh(unit8(W, W_L1 + 0, x0, x1, x2, x3, x4, x5, x6, x7))
    g1 = np.tanh(unit8(W, W_L1 + 9, x0, x1, x2, x3, x4, x5, x6, x7))
    g2 = np.tanh(unit8(W, W_L1 + 18, x0, x1, x2, x3, x4, x5, x6, x7))
    g3 = np.tanh(unit8(W, W_L1 + 27, x0, x1, x2, x3, x4, x5, x6, x7))
    g4 = np.tanh(unit8(W, W_L1 + 36, x0, x1, x2, x3, x4, x5, x6, x7))
    g5 = np.tanh(unit8(W, W_L1 + 45, x0, x1, x2, x3, x4, x5, x6, x7))
    g6 = np.tanh(unit8(W, W_L1 + 54, x0, x1, x2, x3, x4, x5, x6, x7))
    g7 = np.tanh(unit8(W, W_L1 + 63, x0, x1, x2, x3, x4, x5, x6, x7))
    g8 = np.tanh(unit8(W, W_L1 + 72, x0, x1, x2, x3, x4, x5, x6, x7))
    g9 = np.tanh(unit8(W, W_L1 + 81, x0, x1, x2, x3, x4, x5, x6, x7))
    g10 = np.tanh(unit8(W, W_L1 + 90, x0, x1, x2, x3, x4, x5, x6, x7))
    g11 = np.tanh(unit8(W, W_L1 + 99, x0, x1, x2, x3, x4, x5, x6, x7))
    g12 = np.tanh(unit8(W, W_L1 + 108, x0, x1, x2, x3, x4, x5, x6, x7))
    g13 = np.tanh(unit8(W, W_L1 + 117, x0, x1, x2, x3, x4, x5, x6, x7))
    g14 = np.tanh(unit8(W, W_L1 + 126, x0, x1, x2, x3, x4, x5, x6, x7))
    g15 = np.tanh(unit8(W, W_L1 + 135, x0, x1, x2, x3, x4, x5, x6, x7))
    g16 = np.tanh(unit8(W, W_L1 + 144, x0, x1, x2, x3, x4, x5, x6, x7))
    g17 = np.tanh(unit8(W, W_L1 + 153, x0, x1, x2, x3, x4, x5, x6, x7))
    g18 = np.tanh(unit8(W, W_L1 + 162, x0, x1, x2, x3, x4, x5, x6, x7))
    g19 = np.tanh(unit8(W, W_L1 + 171, x0, x1, x2, x3, x4, x5, x6, x7))
    g20 = np.tanh(unit8(W, W_L1 + 180, x0, x1, x2, x3, x4, x5, x6, x7))
    g21 = np.tanh(unit8(W, W_L1 + 189, x0, x1, x2, x3, x4, x5, x6, x7))
    g22 = np.tanh(unit8(W, W_L1 + 198, x0, x1, x2, x3, x4, x5, x6, x7))
    g23 = np.tanh(unit8(W, W_L1 + 207, x0, x1, x2, x3, x4, x5, x6, x7))
    g24 = np.tanh(unit8(W, W_L1 + 216, x0, x1, x2, x3, x4, x5, x6, x7))
    g25 = np.tanh(unit8(W, W_L1 + 225, x0, x1, x2, x3, x4, x5, x6, x7))
    g26 = np.tanh(unit8(W, W_L1 + 234, x0, x1, x2, x3, x4, x5, x6, x7))
    g27 = np.tanh(unit8(W, W_L1 + 243, x0, x1, x2, x3, x4, x5, x6, x7))
    g28 = np.tanh(unit8(W, W_L1 + 252, x0, x1, x2, x3, x4, x5, x6, x7))
    g29 = np.tanh(unit8(W, W_L1 + 261, x0, x1, x2, x3, x4, x5, x6, x7))
    g30 = np.tanh(unit8(W, W_L1 + 270, x0, x1, x2, x3, x4, x5, x6, x7))
    g31 = np.tanh(unit8(W, W_L1 + 279, x0, x1, x2, x3, x4, x5, x6, x7))
    return (g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16, g17, g18, g19, g20, g21, g22,
            g23, g24, g25, g26, g27, g28, g29, g30, g31)


def layer2(W, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16, g17, g18, g19, g20, g21, g22,
           g23, g24, g25, g26, g27, g28, g29, g30, g31):
    """The second hidden layer: tanh(W2 · g + b2) of the first one's outputs g (32)."""
    h0 = np.tanh(unit32(W, W_L2 + 0, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16, g17,
        g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h1 = np.tanh(unit32(W, W_L2 + 33, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16, g17,
        g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h2 = np.tanh(unit32(W, W_L2 + 66, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16, g17,
        g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h3 = np.tanh(unit32(W, W_L2 + 99, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16, g17,
        g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h4 = np.tanh(unit32(W, W_L2 + 132, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16, g17,
        g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h5 = np.tanh(unit32(W, W_L2 + 165, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16, g17,
        g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h6 = np.tanh(unit32(W, W_L2 + 198, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16, g17,
        g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h7 = np.tanh(unit32(W, W_L2 + 231, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16, g17,
        g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h8 = np.tanh(unit32(W, W_L2 + 264, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16, g17,
        g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h9 = np.tanh(unit32(W, W_L2 + 297, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16, g17,
        g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h10 = np.tanh(unit32(W, W_L2 + 330, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h11 = np.tanh(unit32(W, W_L2 + 363, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h12 = np.tanh(unit32(W, W_L2 + 396, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h13 = np.tanh(unit32(W, W_L2 + 429, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h14 = np.tanh(unit32(W, W_L2 + 462, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h15 = np.tanh(unit32(W, W_L2 + 495, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h16 = np.tanh(unit32(W, W_L2 + 528, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h17 = np.tanh(unit32(W, W_L2 + 561, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h18 = np.tanh(unit32(W, W_L2 + 594, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h19 = np.tanh(unit32(W, W_L2 + 627, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h20 = np.tanh(unit32(W, W_L2 + 660, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h21 = np.tanh(unit32(W, W_L2 + 693, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h22 = np.tanh(unit32(W, W_L2 + 726, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h23 = np.tanh(unit32(W, W_L2 + 759, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h24 = np.tanh(unit32(W, W_L2 + 792, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h25 = np.tanh(unit32(W, W_L2 + 825, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h26 = np.tanh(unit32(W, W_L2 + 858, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h27 = np.tanh(unit32(W, W_L2 + 891, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h28 = np.tanh(unit32(W, W_L2 + 924, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h29 = np.tanh(unit32(W, W_L2 + 957, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h30 = np.tanh(unit32(W, W_L2 + 990, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    h31 = np.tanh(unit32(W, W_L2 + 1023, g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14, g15, g16,
        g17, g18, g19, g20, g21, g22, g23, g24, g25, g26, g27, g28, g29, g30, g31))
    return (h0, h1, h2, h3, h4, h5, h6, h7, h8, h9, h10, h11, h12, h13, h14, h15, h16, h17, h18, h19, h20, h21, h22,
            h23, h24, h25, h26, h27, h28, h29, h30, h31)


def mlp_forward(W, o0, o1, o2, o3, o4, o5, o6, o7):
    """The network's output (a_0, a_1) for the observation (o_0, ..., o_7), before the clip."""
    x0 = W[W_SCALE + 0] * o0
    x1 = W[W_SCALE + 1] * o1
    x2 = W[W_SCALE + 2] * o2
    x3 = W[W_SCALE + 3] * o3
    x4 = W[W_SCALE + 4] * o4
    x5 = W[W_SCALE + 5] * o5
    x6 = W[W_SCALE + 6] * o6
    x7 = W[W_SCALE + 7] * o7
    g = layer1(W, x0, x1, x2, x3, x4, x5, x6, x7)
    h = layer2(W, g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7], g[8], g[9], g[10], g[11], g[12], g[13], g[14],
        g[15], g[16], g[17], g[18], g[19], g[20], g[21], g[22], g[23], g[24], g[25], g[26], g[27], g[28], g[29],
        g[30], g[31])
    a0 = unit32(W, W_L3 + 0, h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8], h[9], h[10], h[11], h[12], h[13],
        h[14], h[15], h[16], h[17], h[18], h[19], h[20], h[21], h[22], h[23], h[24], h[25], h[26], h[27], h[28],
        h[29], h[30], h[31])
    a1 = unit32(W, W_L3 + 33, h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8], h[9], h[10], h[11], h[12], h[13],
        h[14], h[15], h[16], h[17], h[18], h[19], h[20], h[21], h[22], h[23], h[24], h[25], h[26], h[27], h[28],
        h[29], h[30], h[31])
    return a0, a1


def rl_init(t, x, y, th, al, ald, v, thd, C):
    """The policy has no internal state: Z = 0."""
    z = 0.0 * t
    return z, z, z, z, z, z, z, z, z, z, z, z


def rl_policy(t, x, y, th, al, ald, v, thd, C, Z, W):
    """The law ``"rl"`` with the weights ``W``: the task's observation of the state toward the goal
    in ``C``, the network, the action clipped to ±1 times ``τ_max`` (the signature of
    :mod:`mipctl._kernels.laws` with ``W`` last; Z passes through)."""
    o = observation(x, y, th, al, ald, v, thd, C[RL_GOAL], C[RL_GOAL + 1], C[RL_GOAL + 2], C[RL_ARENA])
    a0, a1 = mlp_forward(W, o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[7])
    tau_r = C[RL_TAU] * np.minimum(np.maximum(a0, -1.0), 1.0)
    tau_l = C[RL_TAU] * np.minimum(np.maximum(a1, -1.0), 1.0)
    return (tau_r, tau_l, Z[0], Z[1], Z[2], Z[3], Z[4], Z[5], Z[6], Z[7], Z[8], Z[9], Z[10], Z[11])
