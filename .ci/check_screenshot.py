#!/usr/bin/env python3
"""Checks an example's screenshot for what a person would see (not a pixel-exact golden image).

    check_screenshot.py avatar-raised FILE.png   # body centred, right arm up on the screen's right
    check_screenshot.py avatar-down FILE.png     # body centred, no arm above the shoulders
    check_screenshot.py rehab FILE.png           # body, the exercise panel, repetitions counted
    check_screenshot.py body FILE.png            # body centred with its arms, HUD text
    check_screenshot.py avatar-turned FILE.png   # body, and the red turn-back alert at the bottom

Standard library only: a PNG decoder for the 8-bit RGB/RGBA files the examples write.
"""
import colorsys
import struct
import sys
import zlib


def read_png(path):
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path}: not a PNG file")
    pos, idat, header = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            break
    width, height, depth, colour, _, _, interlace = header
    if depth != 8 or colour not in (2, 6) or interlace:
        raise ValueError(f"{path}: only 8-bit RGB/RGBA, non-interlaced PNGs are read")
    bpp = 3 if colour == 2 else 4
    raw = zlib.decompress(idat)
    stride = width * bpp
    rows, prev = [], bytearray(stride)
    for y in range(height):
        kind = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1 : (y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if kind == 1:
                line[i] = (line[i] + a) & 255
            elif kind == 2:
                line[i] = (line[i] + b) & 255
            elif kind == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif kind == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append([tuple(line[x * bpp : x * bpp + 3]) for x in range(width)])
        prev = line
    return width, height, rows


def classify(pixel):
    r, g, b = (c / 255 for c in pixel)
    h, s, v = colorsys.rgb_to_hsv(r, g, b)
    h *= 360
    if 195 <= h <= 245 and s > 0.45 and v > 0.25:
        return "blue"
    if 12 <= h <= 42 and s > 0.6 and v > 0.35:
        return "orange"
    if 90 <= h <= 150 and s > 0.5 and v > 0.45:
        return "green"
    if (h <= 10 or h >= 350) and s > 0.6 and v > 0.6:
        return "red"
    if min(r, g, b) > 0.78:
        return "light"
    return None


def pixels(width, height, rows, kind, box):
    """Pixels of `kind` inside box = (x0, y0, x1, y1) in fractions of the image."""
    x0, y0, x1, y1 = int(box[0] * width), int(box[1] * height), int(box[2] * width), int(box[3] * height)
    return [(x, y) for y in range(y0, y1) for x in range(x0, x1) if classify(rows[y][x]) == kind]


def check(mode, path):
    width, height, rows = read_png(path)
    failures = []
    lit = sum(1 for row in rows for p in row if max(p) > 40)
    if lit < width * height * 0.2:
        failures.append(f"mostly dark: {lit} of {width * height} pixels lit")
    blue = pixels(width, height, rows, "blue", (0.3, 0.1, 0.7, 0.9))
    print(f"{path}: {width}x{height}, blue torso pixels near the centre: {len(blue)}")
    if len(blue) < 1500:
        failures.append(f"no torso near the centre ({len(blue)} blue pixels, want >= 1500)")
        return failures
    top = min(y for _, y in blue)
    centre = sorted(x for x, _ in blue)[len(blue) // 2]
    orange = pixels(width, height, rows, "orange", (0.0, 0.0, 1.0, 1.0))
    above_right = [(x, y) for x, y in orange if y < top - 10 and x > centre]
    above_left = [(x, y) for x, y in orange if y < top - 10 and x < centre]
    print(
        f"  torso top y={top}, centre x={centre}; orange arm pixels: {len(orange)}, "
        f"above the shoulders right of centre: {len(above_right)}, left: {len(above_left)}"
    )
    if len(orange) < 800:
        failures.append(f"no arms ({len(orange)} orange pixels, want >= 800)")
    if mode == "avatar-raised":
        if len(above_right) < 300:
            failures.append(f"right arm not raised on the screen's right ({len(above_right)} pixels, want >= 300)")
        if len(above_left) > 50:
            failures.append(f"left arm raised too ({len(above_left)} pixels above the shoulders)")
    elif mode in ("avatar-down", "rehab"):
        if mode == "avatar-down" and len(above_right) + len(above_left) > 50:
            failures.append(f"an arm above the shoulders ({len(above_right) + len(above_left)} pixels)")
    hud = pixels(width, height, rows, "light", (0.0, 0.0, 0.45, 0.3))
    print(f"  light HUD text pixels top-left: {len(hud)}")
    if len(hud) < 400:
        failures.append(f"HUD text area empty ({len(hud)} light pixels top-left, want >= 400)")
    alert = pixels(width, height, rows, "red", (0.2, 0.8, 0.8, 1.0))
    print(f"  red alert text pixels at the bottom: {len(alert)}")
    if mode == "avatar-turned" and len(alert) < 300:
        failures.append(f"no turn-back alert ({len(alert)} red pixels at the bottom, want >= 300)")
    if mode in ("avatar-raised", "avatar-down") and len(alert) > 50:
        failures.append(f"a turn-back alert facing the camera ({len(alert)} red pixels)")
    if mode == "rehab":
        # The repetitions bar under the panel: green fill, proportional to the count.
        bar = pixels(width, height, rows, "green", (0.55, 0.0, 1.0, 0.35))
        print(f"  green repetition-bar pixels top-right: {len(bar)}")
        if len(bar) < 300:
            failures.append(f"no repetition counted on the bar ({len(bar)} green pixels, want >= 300)")
    return failures


def main():
    if len(sys.argv) != 3 or sys.argv[1] not in ("avatar-raised", "avatar-down", "avatar-turned", "rehab", "body"):
        print(__doc__, file=sys.stderr)
        return 2
    try:
        failures = check(sys.argv[1], sys.argv[2])
    except (OSError, ValueError, zlib.error) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    for f in failures:
        print(f"FAIL {sys.argv[2]}: {f}", file=sys.stderr)
    if not failures:
        print(f"ok {sys.argv[2]}: {sys.argv[1]}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
