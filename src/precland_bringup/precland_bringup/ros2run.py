"""`python -m precland_bringup.ros2run PKG EXE [args...]`: what `ros2 run` does, without the ros2 CLI."""

import os
import sys

from precland_common.ros.processes import ExecutableNotFound, find_executable


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) < 2:
        print("usage: ros2run PKG EXECUTABLE [args...]", file=sys.stderr)
        return 2
    try:
        path = find_executable(argv[0], argv[1])
    except ExecutableNotFound as exc:
        print(f"ros2run: {exc}", file=sys.stderr)
        return 1
    os.execv(str(path), [str(path), *argv[2:]])
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
