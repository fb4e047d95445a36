"""Camera marker tracker (dissertation Section 2.2.2) and a simulated camera on loopback.

The lab set-up: a webcam in front of the water tank, a white background and a black marker on the
manipulator tip, so a contrast threshold separates the marker; its centroid is the tip position.
The image scale (mm per pixel along x and y) comes from a black-and-white checkerboard of 2 mm
squares; lens distortion is not compensated (the dissertation found it cost 30 % more time for
no significant gain).

Units: pixel coordinates (x right, y down, origin top-left) inside the tracker; positions returned
in metres along the image axes, relative to the calibration origin. The simulated camera renders
frames (white background, black disk) and serves them as MJPEG over HTTP on 127.0.0.1, which
``cv2.VideoCapture(url)`` opens like a network camera.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from typing_extensions import Self

SQUARE_M = 0.002  # checkerboard square, 2 mm (Section 2.2.2)


@dataclass(frozen=True)
class Calibration:
    """Image scale: metres per pixel along x and y, and the pixel that maps to (0, 0) m."""

    m_per_px_x: float
    m_per_px_y: float
    origin_px: tuple[float, float] = (0.0, 0.0)

    @property
    def mm_per_px(self) -> tuple[float, float]:
        """(x, y) scale in mm per pixel, as the dissertation reports it."""
        return (self.m_per_px_x * 1e3, self.m_per_px_y * 1e3)

    def to_metres(self, px: tuple[float, float]) -> tuple[float, float]:
        """Pixel (x, y) -> metres (x, y) along the image axes from the origin."""
        return ((px[0] - self.origin_px[0]) * self.m_per_px_x,
                (px[1] - self.origin_px[1]) * self.m_per_px_y)

    def to_pixels(self, xy_m: tuple[float, float]) -> tuple[float, float]:
        """Metres (x, y) -> pixel (x, y)."""
        return (self.origin_px[0] + xy_m[0] / self.m_per_px_x,
                self.origin_px[1] + xy_m[1] / self.m_per_px_y)


def calibrate_checkerboard(image: np.ndarray, inner_corners: tuple[int, int] = (7, 5),
                           square_m: float = SQUARE_M) -> Calibration:
    """Scale from an image of a checkerboard with ``inner_corners`` (columns, rows) of inner
    corners and squares of ``square_m`` metres. The board must be roughly aligned with the image
    axes (as in the lab, flat against the tank). Origin = the first detected corner.

    Raises ValueError if the board is not found.
    """
    import cv2

    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    found, corners = cv2.findChessboardCorners(gray, inner_corners)
    if not found:
        raise ValueError(f"checkerboard with {inner_corners} inner corners not found")
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), crit)
    c = corners.reshape(inner_corners[1], inner_corners[0], 2)
    # the detector may order corners from either end; spacing magnitudes do not care
    dx = np.abs(np.diff(c[:, :, 0], axis=1)).mean()
    dy = np.abs(np.diff(c[:, :, 1], axis=0)).mean()
    if dx == 0 or dy == 0:
        raise ValueError("degenerate checkerboard detection")
    origin = tuple(float(v) for v in c.reshape(-1, 2).min(axis=0))
    return Calibration(square_m / dx, square_m / dy, origin)


class MarkerTracker:
    """Contrast threshold + centroid of the largest dark blob.

    Parameters
    ----------
    threshold : grey level 0..255 below which a pixel is marker; None = Otsu's method per frame.
    min_area_px : smallest blob accepted as the marker (px^2).
    dark_marker : True for a black marker on white (the lab set-up).
    """

    def __init__(self, threshold: int | None = None, min_area_px: float = 20.0,
                 dark_marker: bool = True) -> None:
        self.threshold = threshold
        self.min_area_px = float(min_area_px)
        self.dark_marker = dark_marker

    def locate(self, image: np.ndarray) -> tuple[float, float] | None:
        """Centroid (x, y) in pixels of the marker, or None if no blob is large enough."""
        import cv2

        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        mode = cv2.THRESH_BINARY_INV if self.dark_marker else cv2.THRESH_BINARY
        if self.threshold is None:
            _, mask = cv2.threshold(gray, 0, 255, mode + cv2.THRESH_OTSU)
        else:
            _, mask = cv2.threshold(gray, self.threshold, 255, mode)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        best, best_area = None, self.min_area_px
        for cnt in contours:
            m = cv2.moments(cnt)
            if m["m00"] >= best_area:
                best, best_area = m, m["m00"]
        if best is None:
            return None
        return (best["m10"] / best["m00"], best["m01"] / best["m00"])


class CameraTracker:
    """OpenCV capture + MarkerTracker + Calibration: tip position in metres per frame.

    ``source`` is a device index (0 = first webcam) or a URL (e.g. SimCamera.url); for a URL,
    opening and each read give up after ``timeout_s`` seconds.
    """

    def __init__(self, source: int | str, calibration: Calibration,
                 tracker: MarkerTracker | None = None, timeout_s: float = 5.0) -> None:
        self.source = source
        self.timeout_s = float(timeout_s)
        self.calibration = calibration
        self.tracker = tracker or MarkerTracker()
        self._cap = None
        self.frames = 0
        self.misses = 0

    def open(self) -> Self:
        """Open the capture; raises OSError with the source if it cannot be opened."""
        import cv2

        if isinstance(self.source, str):
            # network streams: bounded open and read, so a dead camera cannot hang the caller
            ms = int(self.timeout_s * 1000)
            self._cap = cv2.VideoCapture(self.source, cv2.CAP_FFMPEG,
                                         [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, ms,
                                          cv2.CAP_PROP_READ_TIMEOUT_MSEC, ms])
        else:
            self._cap = cv2.VideoCapture(self.source)
        if not self._cap.isOpened():
            self._cap = None
            raise OSError(f"cannot open camera {self.source!r}")
        return self

    def read(self) -> tuple[float, float] | None:
        """Grab one frame; returns the marker position (x, y) in m, or None if not found."""
        if self._cap is None:
            raise RuntimeError("camera not open; call open() first")
        ok, frame = self._cap.read()
        if not ok:
            raise OSError(f"camera {self.source!r} returned no frame")
        self.frames += 1
        px = self.tracker.locate(frame)
        if px is None:
            self.misses += 1
            return None
        return self.calibration.to_metres(px)

    def close(self) -> None:
        """Release the capture."""
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    def __enter__(self) -> Self:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()


# ---- rendering and the simulated camera -----------------------------------------------------------

def render_marker(xy_m: tuple[float, float], calibration: Calibration,
                  size_px: tuple[int, int] = (640, 480), radius_m: float = 0.003,
                  noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """BGR image (H, W, 3) uint8: white background, black disk of ``radius_m`` at ``xy_m``."""
    import cv2

    w, h = size_px
    img = np.full((h, w, 3), 255, np.uint8)
    cx, cy = calibration.to_pixels(xy_m)
    r = radius_m / calibration.m_per_px_x
    # draw with 4 bits of sub-pixel precision so the centroid is not snapped to whole pixels
    cv2.circle(img, (round(cx * 16), round(cy * 16)), round(r * 16), (0, 0, 0),
               -1, lineType=cv2.LINE_AA, shift=4)
    if noise > 0:
        rng = np.random.default_rng(seed)
        img = np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)
    return img


def render_checkerboard(squares: tuple[int, int] = (8, 6), square_px: float = 40.0,
                        size_px: tuple[int, int] = (640, 480),
                        origin_px: tuple[float, float] = (100.0, 80.0)) -> np.ndarray:
    """BGR image of a checkerboard with ``squares`` (columns, rows) of ``square_px`` pixels."""
    w, h = size_px
    img = np.full((h, w, 3), 255, np.uint8)
    for j in range(squares[1]):
        for i in range(squares[0]):
            if (i + j) % 2 == 0:
                x0 = round(origin_px[0] + i * square_px)
                y0 = round(origin_px[1] + j * square_px)
                x1 = round(origin_px[0] + (i + 1) * square_px)
                y1 = round(origin_px[1] + (j + 1) * square_px)
                img[y0:y1, x0:x1] = 0
    return img


class SimCamera:
    """MJPEG-over-HTTP camera on 127.0.0.1 serving rendered frames.

    ``frame_fn(k, t_s) -> BGR image`` renders frame k at time t; ``fps`` sets the rate. Every
    client connection gets its own stream starting at frame 0. ``url`` is for cv2.VideoCapture.
    After ``max_frames`` frames the connection is held open silently for ``stall_s`` seconds
    (a stalled camera, for timeout tests).
    """

    def __init__(self, frame_fn: Callable[[int, float], np.ndarray], fps: float = 30.0,
                 host: str = "127.0.0.1", port: int = 0, jpeg_quality: int = 95,
                 max_frames: int | None = None, stall_s: float = 0.0) -> None:
        self.frame_fn = frame_fn
        self.stall_s = float(stall_s)
        self.fps = float(fps)
        self.jpeg_quality = int(jpeg_quality)
        self.max_frames = max_frames
        self.frames_served = 0
        self._stop = threading.Event()
        cam = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):
                if self.path not in ("/", "/stream.mjpg"):
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.send_header("Cache-Control", "no-cache")
                self.end_headers()
                cam._stream(self.wfile)

            def log_message(self, *args) -> None:
                return

        self._httpd = ThreadingHTTPServer((host, port), Handler)
        self._httpd.daemon_threads = True
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """Stream address, e.g. http://127.0.0.1:PORT/stream.mjpg."""
        host, port = self._httpd.server_address[:2]
        return f"http://{host}:{port}/stream.mjpg"

    def _stream(self, wfile) -> None:
        import cv2

        period = 1.0 / self.fps
        t0 = time.monotonic()
        k = 0
        while not self._stop.is_set() and (self.max_frames is None or k < self.max_frames):
            img = self.frame_fn(k, k * period)
            ok, jpg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            if not ok:
                return
            data = jpg.tobytes()
            try:
                wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: "
                            + str(len(data)).encode() + b"\r\n\r\n" + data + b"\r\n")
                wfile.flush()
            except OSError:
                return  # the client went away
            self.frames_served += 1
            k += 1
            delay = t0 + k * period - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
        # a stalled camera: the connection stays open but no frame comes
        self._stop.wait(self.stall_s)

    def start(self) -> Self:
        """Serve in a background thread. Returns self."""
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="SimCamera",
                                        daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the socket."""
        self._stop.set()
        self._httpd.shutdown()
        self._httpd.server_close()
        if self._thread is not None:
            with contextlib.suppress(RuntimeError):
                self._thread.join(timeout=2.0)
            self._thread = None

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
