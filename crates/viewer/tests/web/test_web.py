#!/usr/bin/env python3
"""Browser smoke test of the handsynth web viewer.

Usage: test_web.py URL [--shots DIR]

URL is the served bundle's index.html (scripts/test-web.sh builds and serves it). Opens it in
Debian's headless Chromium through Playwright (no browser download), twice:

* ``gl``: ``?backend=gl`` forces WebGL2 (ANGLE on SwiftShader);
* ``webgpu``: the Chromium flag set under which WebGPU renders on SwiftShader here
  (see ECOSYSTEM.md §3.1); the title must then report wgpu's ``BrowserWebGpu`` backend.

Each run asserts, from an element screenshot of the canvas:

1. the title reached ``handsynth ready: ...``, and no page error or "panicked" was logged;
2. the hand was drawn: at the points where the viewer reports projecting the model's joints
   and nails (``handsynth.projection_json()``), pixels of that layer's colour are present;
3. loading a second model (the nominal hand scaled by 1.3, renamed) through the page's JS
   hook adds pixels of the second layer's colour at its projected points and changes the
   picture.

Negative control: the same pixel check run on a page started without a model
(``?model=none``) must fail, so a blank canvas that still reports "ready" cannot pass.
"""

from __future__ import annotations

import argparse
import io
import json
import shutil
import sys
import time

from PIL import Image
from playwright.sync_api import sync_playwright

BASE_ARGS = [
    "--no-sandbox",
    "--disable-background-networking",
    "--enable-unsafe-swiftshader",
    "--disable-component-update",
    "--no-first-run",
]
GL_ARGS = ["--disable-gpu"]
# --disable-gpu would leave WebGPU's canvas blank; this is the set that renders (ECOSYSTEM.md).
WEBGPU_ARGS = [
    "--enable-unsafe-webgpu",
    "--enable-features=Vulkan,WebGPU",
    "--use-vulkan=swiftshader",
    "--use-webgpu-adapter=swiftshader",
    "--use-angle=swiftshader",
]
# A point counts as drawn when a pixel within RADIUS px has every channel within TOL of the
# layer colour; a layer counts as drawn when at least MIN_FRACTION of its points are.
RADIUS = 3
TOL = 40
MIN_FRACTION = 0.6


class Failure(AssertionError):
    pass


def near_colour(px, colour) -> bool:
    return all(abs(int(a) - int(b)) <= TOL for a, b in zip(px[:3], colour))


def drawn_fraction(img: Image.Image, points, colour, scale: float) -> float:
    """Fraction of `points` (CSS px) with a pixel of `colour` nearby in `img` (device px)."""
    if not points:
        return 0.0
    rgb = img.convert("RGB")
    w, h = rgb.size
    pix = rgb.load()
    hits = 0
    for x, y in points:
        cx, cy = int(round(x * scale)), int(round(y * scale))
        found = False
        for dy in range(-RADIUS, RADIUS + 1):
            for dx in range(-RADIUS, RADIUS + 1):
                px, py = cx + dx, cy + dy
                if 0 <= px < w and 0 <= py < h and near_colour(pix[px, py], colour):
                    found = True
                    break
            if found:
                break
        hits += found
    return hits / len(points)


def count_colour(img: Image.Image, colour) -> int:
    rgb = img.convert("RGB")
    b = rgb.tobytes()
    return sum(1 for i in range(0, len(b), 3) if near_colour(b[i:i + 3], colour))


def check_layer(img, layer, scale, what):
    frac = drawn_fraction(img, layer["points"], layer["colour"], scale)
    n = count_colour(img, layer["colour"])
    print(f"  {what}: layer '{layer['name']}' colour {layer['colour']}: "
          f"{frac:.0%} of {len(layer['points'])} projected points drawn, {n} pixels of its colour")
    if frac < MIN_FRACTION or n < 200:
        raise Failure(f"{what}: layer '{layer['name']}' not drawn where it projects "
                      f"({frac:.0%} of points, {n} pixels)")


def scaled_model(text: str, s: float, name: str) -> str:
    """The model scaled about the base origin: Plücker moments and dual parts scale with s."""
    doc = json.loads(text)

    def walk(v):
        if isinstance(v, dict):
            return {k: ([c * s for c in x] if k in ("moment", "dual") else walk(x))
                    for k, x in v.items()}
        if isinstance(v, list):
            return [walk(x) for x in v]
        return v

    out = walk(doc)
    out["name"] = name
    return json.dumps(out)


class Page:
    def __init__(self, browser, url, shots, tag):
        self.tag = tag
        self.shots = shots
        self.errors: list[str] = []
        self.console: list[str] = []
        self.page = browser.new_page(viewport={"width": 1100, "height": 750})
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("console", lambda m: self.console.append(f"{m.type}: {m.text}"))
        t0 = time.time()
        self.page.goto(url)
        try:
            self.page.wait_for_function(
                "document.title.startsWith('handsynth ready') || document.title.startsWith('handsynth error')",
                timeout=60_000)
        except Exception as e:
            raise Failure(f"{tag}: page never reported ready or error: {e}\n" + "\n".join(self.console[-20:]))
        self.title = self.page.title()
        print(f"  {tag}: title {self.title!r} after {time.time() - t0:.1f} s")
        if not self.title.startswith("handsynth ready"):
            raise Failure(f"{tag}: {self.title}\n" + "\n".join(self.console[-20:]))
        time.sleep(1.0)

    def shot(self, name) -> Image.Image:
        png = self.page.locator("#handsynth_canvas").screenshot()
        if self.shots:
            with open(f"{self.shots}/{self.tag}-{name}.png", "wb") as f:
                f.write(png)
        return Image.open(io.BytesIO(png))

    def projection(self):
        return json.loads(self.page.evaluate("window.handsynth.projection_json()"))

    def scale(self) -> float:
        return float(self.page.evaluate("window.devicePixelRatio"))

    def assert_clean(self):
        panics = [m for m in self.console if "panicked" in m]
        if self.errors or panics:
            raise Failure(f"{self.tag}: page errors {self.errors} panics {panics}")


def run(browser, base_url, tag, query, expect_backend, shots):
    print(f"[{tag}]")
    page = Page(browser, base_url + query, shots, tag)
    if expect_backend not in page.title:
        raise Failure(f"{tag}: expected backend {expect_backend!r} in title {page.title!r}")
    img1 = page.shot("nominal")
    proj = page.projection()
    scale = page.scale()
    if len(proj["layers"]) != 1:
        raise Failure(f"{tag}: expected one layer at start, got {proj['layers']}")
    check_layer(img1, proj["layers"][0], scale, "nominal hand")

    nominal = page.page.evaluate("window.handsynth.nominal_model_json()")
    page.page.evaluate("([n, t]) => window.handsynthLoadJson(n, t)",
                       ["second.json", scaled_model(nominal, 1.3, "scaled hand")])
    deadline = time.time() + 10
    while len(page.projection()["layers"]) < 2:
        if time.time() > deadline:
            raise Failure(f"{tag}: the second model never appeared")
        time.sleep(0.2)
    time.sleep(0.5)
    img2 = page.shot("two-models")
    proj2 = page.projection()
    second = proj2["layers"][1]
    if second["colour"] == proj2["layers"][0]["colour"]:
        raise Failure(f"{tag}: both layers have the same colour")
    check_layer(img2, second, scale, "second model")
    a, b = img1.convert("RGB"), img2.convert("RGB")
    ab, bb = a.tobytes(), b.tobytes()
    changed = sum(1 for i in range(0, len(ab), 3) if ab[i:i + 3] != bb[i:i + 3]) if a.size == b.size else a.size[0] * a.size[1]
    print(f"  {tag}: {changed} pixels changed by loading the second model")
    if changed < 1000:
        raise Failure(f"{tag}: loading a second model did not change the picture ({changed} px)")
    page.assert_clean()

    # Negative control: without a model the same check must fail.
    empty = Page(browser, base_url + query + "&model=none", shots, tag + "-empty")
    img0 = empty.shot("empty")
    try:
        check_layer(img0, proj["layers"][0], scale, "negative control (no model)")
    except Failure:
        print(f"  {tag}: negative control ok: the check fails on a page without a model")
    else:
        raise Failure(f"{tag}: the pixel check passed on a page WITHOUT a model; it proves nothing")
    empty.assert_clean()
    page.page.close()
    empty.page.close()


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("url", help="URL of the served index.html")
    ap.add_argument("--shots", help="folder for the screenshots")
    ap.add_argument("--only", choices=["gl", "webgpu"])
    args = ap.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if not chromium:
        print("test_web: Debian's chromium is not installed (apt-get install chromium)", file=sys.stderr)
        return 2
    runs = [("gl", "?backend=gl", BASE_ARGS + GL_ARGS, "wgpu Gl"),
            ("webgpu", "?backend=auto", BASE_ARGS + WEBGPU_ARGS, "BrowserWebGpu")]
    failures = []
    with sync_playwright() as p:
        for tag, query, flags, backend in runs:
            if args.only and tag != args.only:
                continue
            browser = p.chromium.launch(executable_path=chromium, args=flags, headless=True)
            try:
                run(browser, args.url, tag, query, backend, args.shots)
            except Failure as e:
                print(f"FAIL {e}", file=sys.stderr)
                failures.append(tag)
            finally:
                browser.close()
    if failures:
        print(f"test_web: FAILED: {', '.join(failures)}", file=sys.stderr)
        return 1
    print("test_web: ok (WebGL2 and WebGPU)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
