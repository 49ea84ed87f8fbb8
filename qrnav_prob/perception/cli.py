"""`qrnav decode IMAGE...`."""

from __future__ import annotations

import sys

import numpy as np


def add_decode_parser(sub) -> None:
    d = sub.add_parser("decode", help="print every QR payload found in image files (exit 2 if one could not be "
                                      "read)")
    d.add_argument("images", nargs="+", metavar="IMAGE")
    d.set_defaults(func=_decode)


def printable(text: str) -> str:
    """A payload as one safe line: non-printable characters (a newline that would forge another output line,
    terminal escapes) as Python escapes, the rest as is."""
    return "".join(ch if ch.isprintable() and ch != "\\" else ch.encode("unicode_escape").decode("ascii")
                   for ch in text)


def _decode(args) -> int:
    import cv2  # cv2: a slow import only this command needs

    from .decode import SignReader  # (and zxing-cpp)

    reader = SignReader()
    failed = 0
    for path in args.images:
        try:
            data = np.fromfile(path, np.uint8)
            frame = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
            why = "empty file" if not data.size else "not an image OpenCV can decode"
        except OSError as exc:
            frame, why = None, exc.strerror or type(exc).__name__
        if frame is None:
            print(f"qrnav decode: {printable(path)}: cannot read an image ({why})", file=sys.stderr)
            failed += 1
            continue
        found = reader.decode(frame)
        print(f"{printable(path)}: " + (" ".join(printable(d.text) for d in found) if found else "none"))
    return 2 if failed else 0
