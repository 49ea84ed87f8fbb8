"""`qrnav decode IMAGE...`."""

from __future__ import annotations


def add_decode_parser(sub) -> None:
    d = sub.add_parser("decode", help="print every QR payload found in image files")
    d.add_argument("images", nargs="+", metavar="IMAGE")
    d.set_defaults(func=_decode)


def _decode(args) -> int:
    import cv2  # cv2: a slow import only this command needs

    from .decode import SignReader  # (and zxing-cpp)

    reader = SignReader()
    for path in args.images:
        frame = cv2.imread(path, cv2.IMREAD_COLOR)
        if frame is None:
            print(f"{path}: unreadable image")
            continue
        found = reader.decode(frame)
        print(f"{path}: " + (" ".join(d.text for d in found) if found else "none"))
    return 0
