"""The report's clips: a short animated GIF of a run's ``best.mp4``, and the thesis's caption for it.

A clip is the video's first ``CLIP_SECONDS`` at ``CLIP_FPS``, ``CLIP_WIDTH`` pixels wide (its height
keeps the video's aspect), in a palette made from the clip itself (ffmpeg's palettegen/paletteuse):
one call of the ffmpeg that the ``imageio-ffmpeg`` wheel ships.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

from allibot.record.results import BEST_VIDEO, Header

CLIP_DIR = "clips"  # beside report.md
CLIP_SECONDS, CLIP_FPS, CLIP_WIDTH = 8, 10, 320
# One palette for the whole clip, from its own frames: a GIF holds 256 colours, and the floor's and
# the water's gradients band without one made for them.
FILTER = f"fps={CLIP_FPS},scale={CLIP_WIDTH}:-1:flags=lanczos,split[a][b];[a]palettegen[p];[b][p]paletteuse"


def make_gif(video: Path, gif: Path) -> Path:
    """``gif`` written from ``video`` (as ``<gif>.part``, renamed once complete, so a reader never sees
    half a clip). Raises ``RuntimeError`` with ffmpeg's message when it fails."""
    import imageio_ffmpeg

    gif.parent.mkdir(parents=True, exist_ok=True)
    partial = gif.with_name(gif.name + ".part")
    command = [
        imageio_ffmpeg.get_ffmpeg_exe(),
        *("-nostdin", "-v", "error", "-y"),
        *("-t", str(CLIP_SECONDS), "-i", str(video)),
        *("-filter_complex", FILTER, "-loop", "0", "-f", "gif", str(partial)),
    ]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        partial.unlink(missing_ok=True)
        message = done.stderr.strip().splitlines()
        raise RuntimeError(f"ffmpeg exited {done.returncode}: {message[-1] if message else 'no message'}")
    os.replace(partial, gif)
    return gif


def best_video(source: str, backend: str, scratch: Path, uri: str | None = None) -> Path | str:
    """The ``best.mp4`` of the run at ``source``: the file in its run folder, or, with ``uri`` (``source``
    is then an MLflow run id), its run's artifact downloaded into ``scratch``; else the reason there is
    none, as a phrase."""
    if backend == "robot":
        return "the robot has no renderer"
    if uri is None:
        video = Path(source) / BEST_VIDEO
        return video if video.is_file() else f"no {BEST_VIDEO} in its run folder (tracking.video=false?)"
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    if BEST_VIDEO not in {a.path for a in client.list_artifacts(source)}:
        return f"its MLflow run has no {BEST_VIDEO} artifact (tracking.video=false?)"
    return Path(client.download_artifacts(source, BEST_VIDEO, str(scratch)))


def clip_name(header: Header) -> str:
    """``rough_+5_trot.gif``, ``water_anguilliform.gif``: a file name per case (terrain, slope, gait)."""
    where = "water" if header.terrain == "water" else f"{header.terrain}_{header.slope_deg:+g}"
    return f"{where}_{header.gait}.gif"


def thesis_caption(header: Header, evaluations: int, seed_points: int) -> tuple[str, str | None]:
    """The caption of the thesis's figure for this case, with the run's own K_E and K_S in place of the
    thesis's 15 and 3, and that figure's number (None for a case the thesis has no figure of: the
    slippery floor, a slope outside -5..+5 or between whole degrees, another terrain).

    The thesis's simulated slope figures are Fig. 6-4 (-5°) to Fig. 6-14 (+5°), its swimming one
    Fig. 6-20 (on the physical robot; its caption fits the simulated swim as well)."""
    budget = f"(number of iterations used are {evaluations} and seed points {seed_points})"
    slope = header.slope_deg
    if header.terrain == "water":
        return f"Optimization with swimming in water {budget}", "6-20"
    if header.terrain == "rough":
        figure = f"6-{9 + int(slope)}" if slope == int(slope) and -5 <= slope <= 5 else None
        if header.backend == "robot":  # the thesis's physical figures are not one per slope
            figure = None
        return f"Optimization for slope with an inclination of {slope:+g}° {budget}", figure
    floor = "the slippery floor" if header.terrain == "slip" else f"the {header.terrain} terrain"
    return f"Optimization on {floor} with an inclination of {slope:+g}° {budget}", None
