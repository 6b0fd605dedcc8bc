"""The camera's renderer process: `python -m uav_corridor.sim.renderer FD`.

Started by `sim.camera.CameraLink` with one end of a socket pair as FD. Protocol (pickled
messages on a multiprocessing Connection): first (WorldSpec, CameraModel, RendererSettings)
in, ("ready", video URL) or ("error", reason) out; then ("render", seq, stamp, view matrix,
want image) in, ("frame", seq, stamp, render seconds, BGR image or None) out, until
("stop",) or the parent goes away. Each frame is also published on the MJPEG video link.
"""

from __future__ import annotations

import signal
import sys
import time
from multiprocessing.connection import Connection


def serve(conn: Connection) -> None:
    from uav_corridor.camera.mjpeg import MjpegError, MjpegServer
    from uav_corridor.sim.camera import Renderer

    world, model, settings = conn.recv()
    try:
        server = MjpegServer(settings.video_host, settings.video_port,
                             settings.jpeg_quality).start()
        renderer = Renderer(world, model, settings.near_m, settings.far_m)
    except (MjpegError, OSError, RuntimeError) as exc:
        conn.send(("error", str(exc)))
        return
    conn.send(("ready", server.url))
    try:
        while True:
            msg = conn.recv()
            if msg[0] != "render":
                break
            _, seq, stamp_s, view, want_image = msg
            start = time.perf_counter()
            image = renderer.render_view(view)
            render_s = time.perf_counter() - start
            server.publish(image)
            conn.send(("frame", seq, stamp_s, render_s, image if want_image else None))
    except (EOFError, OSError):
        pass  # the simulation went away
    finally:
        server.close()
        renderer.close()


def main(argv: list[str]) -> int:
    if len(argv) != 2 or not argv[1].isdigit():
        print("usage: python -m uav_corridor.sim.renderer FD", file=sys.stderr)
        return 2
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops us (Ctrl-C hits both)
    serve(Connection(int(argv[1])))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
