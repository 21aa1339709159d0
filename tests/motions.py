"""Camera motions for readout tests: simulator clips whose readout smooth motion shows."""

from __future__ import annotations

import numpy as np

from rsfix.data.synth import Motion, SynthConfig, render_rs_frames


def turning_pan(
    gamma: float, accelerating: bool, seed: int = 3, n_frames: int = 32, width: int = 320, height: int = 240
) -> list[np.ndarray]:
    """A pan that slows, stops and turns back (yaw rate 2.5 deg/frame * tanh, a pitch that does the
    same a third as much) with hand tremor and a camera translation over planes at several depths
    (parallax present); ``accelerating=False``: the same peak rate held constant, no tremor."""
    t = np.arange(-4.0, n_frames + 4.0, 0.25)
    peak, tau = np.deg2rad(2.5), 5.0
    rot = np.zeros((len(t), 3))
    if accelerating:
        rot[:, 1] = -peak * tau * np.log(np.cosh((t - n_frames / 2) / tau))
        rot[:, 0] = 0.3 * peak * tau * np.log(np.cosh((t - n_frames / 3) / tau))
    else:
        rot[:, 1] = peak * (t - n_frames / 2)
    motion = Motion(
        omega=(0.0, 0.0, 0.0),
        velocity=(0.01, -0.004, 0.02),
        path_t=tuple(float(x) for x in t),
        path_r=tuple(tuple(float(x) for x in r) for r in rot),
        # 0.01-0.02 deg of hand tremor at 7-12 Hz (30 fps); tremor is acceleration too (alone, with
        # a constant pan rate, it told 0.60 here), so the constant-rate clip has none.
        shake_amp=((0.0004, 0.0003, 0.0002), (0.0003, 0.0004, 0.0002)) if accelerating else (),
        shake_freq=((0.31, 0.27, 0.36), (0.22, 0.41, 0.25)) if accelerating else (),
        shake_phase=((0.3, 1.1, 2.0), (2.5, 0.7, 1.9)) if accelerating else (),
    )
    return render_rs_frames(
        seed, SynthConfig(width=320, height=240, gamma=gamma, scene="planes", textures="val"), n_frames, motion
    )
