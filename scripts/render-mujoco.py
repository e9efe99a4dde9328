#!/usr/bin/env python3
"""Headless MuJoCo render of a handsynth MJCF model (``handsynth model --format mjcf`` or the
``model.mjcf.xml`` that ``handsynth solve`` writes) to a PNG.

    python3 scripts/render-mujoco.py fit/model.mjcf.xml -o hand.png [--curl 0.3]

The hand is posed with every flexion joint (a range starting at 0 or above) at ``--curl`` of
its range and the others at 0 (clipped into their ranges), so the fingers and their marker
squares are seen from above the back of the hand. Needs the Python packages ``mujoco`` and
``pillow`` (``pip install mujoco pillow``) and an offscreen OpenGL: ``MUJOCO_GL=egl``
(Debian package ``libegl1`` with Mesa's ``libegl-mesa0``, the default here) or
``MUJOCO_GL=osmesa`` (``libosmesa6`` and PyOpenGL; scripts/setup.sh installs only the EGL
packages).
"""

import argparse
import os
import re
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

#: Added to the model for the picture only: a bigger offscreen buffer, a sky gradient and a
#: soft headlight.
SCENE = (
    '<visual><global offwidth="{w}" offheight="{h}"/>'
    '<headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/></visual>'
    '<asset><texture type="skybox" builtin="gradient" rgb1="0.97 0.98 1" rgb2="0.70 0.76 0.84" '
    'width="256" height="256"/></asset>'
)


def pose(model: mujoco.MjModel, curl: float) -> np.ndarray:
    """Flexion joints at `curl` of their range, the others at 0, all within range."""
    q = np.zeros(model.nq)
    for j in range(model.njnt):
        lo, hi = model.jnt_range[j]
        a = model.jnt_qposadr[j]
        q[a] = lo + curl * (hi - lo) if lo >= 0.0 else np.clip(0.0, lo, hi)
    return q


def render(mjcf_path: str, width: int = 960, height: int = 720, curl: float = 0.3,
           azimuth: float = 270.0, elevation: float = -60.0) -> np.ndarray:
    """The RGB image (height, width, 3) of the model at the `curl` pose."""
    with open(mjcf_path, encoding="utf-8") as f:
        text = f.read()
    text, n = re.subn(r"(<mujoco[^>]*>)", r"\1" + SCENE.format(w=width, h=height), text,
                      count=1)
    if n != 1:
        raise ValueError(f"{mjcf_path}: no <mujoco> element: not an MJCF file")
    model = mujoco.MjModel.from_xml_string(text)
    data = mujoco.MjData(model)
    data.qpos[:] = pose(model, curl)
    mujoco.mj_forward(model, data)
    # Frame the bodies: their centre, and a distance that fits their extent.
    pts = data.geom_xpos
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    extent = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = centre
    cam.distance = 1.6 * extent
    cam.azimuth = azimuth
    cam.elevation = elevation
    with mujoco.Renderer(model, height=height, width=width) as r:
        r.update_scene(data, camera=cam)
        return r.render()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mjcf", help="MJCF file (model.mjcf.xml)")
    ap.add_argument("-o", "--output", required=True, help="PNG to write")
    ap.add_argument("--width", type=int, default=960)
    ap.add_argument("--height", type=int, default=720)
    ap.add_argument("--curl", type=float, default=0.3,
                    help="flexion as a fraction of each flexion joint's range (default 0.3)")
    ap.add_argument("--azimuth", type=float, default=270.0, help="camera azimuth, degrees")
    ap.add_argument("--elevation", type=float, default=-60.0, help="camera elevation, degrees")
    a = ap.parse_args()
    try:
        from PIL import Image
    except ImportError:
        print("render-mujoco: needs pillow (pip install pillow)", file=sys.stderr)
        return 1
    img = render(a.mjcf, a.width, a.height, a.curl, a.azimuth, a.elevation)
    Image.fromarray(img).save(a.output)
    print(f"render-mujoco: wrote {a.output} ({a.width}x{a.height}, MUJOCO_GL="
          f"{os.environ['MUJOCO_GL']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
