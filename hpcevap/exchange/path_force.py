"""Particle path force (Algorithm 1 line 19).

The paper lists the step but does not define it; §6.3 says the wetting history "allows for a realistic
rendering of particle paths down surfaces". Our interpretation: water runs along paths that are already
wet (a pre-wetted surface has a lower contact angle and less pinning). A particle within one SPH support
radius R of a textured rigid feels a tangential acceleration toward the wetness-weighted centre of the
texels around it,

    omega_t = max(m_t / m_max_t, exp(-wet_time_t / tau)),
    d = sum_t W_t omega_t (x_t - x_i) / sum_t W_t,   W_t = 1 - |x_t - x_i| / R,
    a_i = strength * (d - (d . n) n) / R,

with n the W-weighted texel normal and tau the wetting exclusion time. |d| <= R so |a_i| <= strength; on a
uniformly wet or dry surface d vanishes and so does the force. It is an external force on the liquid (like
adhesion to the wall, it does not conserve momentum); it is applied as a velocity change a dt, which the
liquid's next move (Algorithm 1 line 2, "forces of the last iteration") integrates. No mass or heat moves.
"""

from __future__ import annotations

import warp as wp

from hpcevap.exchange.texel_bins import TexelBins, bin_hi, bin_lo, box_bin, box_bins


@wp.kernel
def path_force(
    bins: TexelBins,
    texel_x: wp.array(dtype=wp.vec3),
    texel_normal: wp.array(dtype=wp.vec3),
    texel_mass: wp.array(dtype=wp.float64),
    texel_max_mass: wp.array(dtype=wp.float64),
    texel_wet_time: wp.array(dtype=wp.float32),
    particle_x: wp.array(dtype=wp.vec3),
    particle_active: wp.array(dtype=wp.int32),
    radius: float,
    tau: float,
    strength: float,
    dt: float,
    particle_v: wp.array(dtype=wp.vec3),
):
    """A block per particle (``texel_bins``): the lanes share its texels, ``tile_sum`` adds their sums."""
    i, lane = wp.tid()
    if particle_active[i] == 0:
        return
    x = particle_x[i]
    w_sum = float(0.0)  # noqa: UP018 (Warp: a variable changed inside a dynamic loop must not be a literal)
    d = wp.vec3(0.0)
    n = wp.vec3(0.0)
    lo = bin_lo(bins, x, radius)
    hi = bin_hi(bins, x, radius)
    for q in range(box_bins(lo, hi)):
        c = box_bin(bins, lo, hi, q)
        for k in range(bins.start[c] + lane, bins.start[c + 1], wp.block_dim()):
            t = bins.texel[k]
            r = texel_x[t] - x
            dist = wp.length(r)
            if dist < radius:
                w = 1.0 - dist / radius
                fill = float(0.0)  # noqa: UP018 (Warp: a variable changed inside a dynamic loop must not be a literal)
                if texel_max_mass[t] > wp.float64(0.0):
                    fill = float(texel_mass[t] / texel_max_mass[t])
                omega = wp.max(fill, wp.exp(-texel_wet_time[t] / wp.max(tau, 1.0e-6)))
                d += w * omega * r
                n += w * texel_normal[t]
                w_sum += w
    w_sum = wp.tile_sum(wp.tile(w_sum))[0]
    d = wp.tile_sum(wp.tile(d, preserve_type=True))[0]
    n = wp.tile_sum(wp.tile(n, preserve_type=True))[0]
    if lane != 0 or w_sum <= 0.0:
        return
    d = d / w_sum
    ln = wp.length(n)
    if ln > 0.0:
        n = n / ln
    tangential = d - wp.dot(d, n) * n
    particle_v[i] = particle_v[i] + (strength * dt / radius) * tangential
