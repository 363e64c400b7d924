"""From a trained STATE to flights: sample planar projections over a region, reconstruct each
into ordered waypoints (``M^T`` picks the candidate), give them altitudes from the real class
profiles and times from a real training flight's speeds (``state/speed.py``), and write them as
DEWS reads them (one CSV of ``dews.trajectory.Trajectory`` rows) with one 128x128 planar PNG per
flight, like the real ones.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from .altitude import AltitudeModel, default_altitude_model, sample_altitudes
from .geo import Region, pixel_to_xy, region_tensor
from .io import write_text
from .reconstruct import candidates, path_image, reconstruct
from .speed import default_speed_model
from .threat_paths import ThreatOverMap

__all__ = ["CLASS_SPEED_KMH", "Generated", "generate", "to_trajectory", "write_generated"]

#: Mean speed per class in the real data (seed Table 3.1: safe 8.36, threatening 14.1 km/h); time
#: stamps now follow a real training flight's speeds instead (``state/speed.py``).
CLASS_SPEED_KMH = {0: 8.36, 1: 14.1}


@dataclass
class Generated:
    planar: np.ndarray           # (128, 128) bool, the generator's projection
    path: np.ndarray             # (m, 2) row/col, reconstructed order
    trajectory: object           # dews.trajectory.Trajectory


def to_trajectory(path: np.ndarray, region: Region, city, theta: int, altitude: AltitudeModel,
                  rng: np.random.Generator, flight_id: str):
    from dews.trajectory import Trajectory

    x, y = pixel_to_xy(region, path[:, 0], path[:, 1])
    lat, lon = city.projection.to_latlon(x, y)
    step = np.hypot(np.diff(x), np.diff(y))
    t = default_speed_model().timestamps(step, theta, rng)  # a real training flight's speeds (state/speed.py)
    alt = sample_altitudes(altitude, theta, len(path), rng)
    return Trajectory(t=t, lat=lat, lon=lon, alt=alt, drone_id="state-synthetic", model="Unknown model",
                      flight_id=flight_id, meta={"threat": int(theta), "region": region.name})


def generate(trained, city, region: Region, theta: int, n: int, seed: int = 0, *, longest: bool = False,
             altitude: AltitudeModel | None = None, progress: bool = False) -> list[Generated]:
    """``n`` flights of class ``theta`` over ``region`` (seeded). Projections with no waypoint
    are drawn again (up to 10 rounds), so every flight has at least one waypoint. ``altitude``
    defaults to the released profiles with correlations fitted on the training flights."""
    from tqdm import tqdm

    altitude = default_altitude_model() if altitude is None else altitude
    gen = torch.Generator().manual_seed(seed)
    rng = np.random.default_rng(seed)
    f1 = torch.as_tensor(region_tensor(city, region))[None]
    planars: list[np.ndarray] = []
    for _ in range(10):
        need = n - len(planars)
        if need <= 0:
            break
        batch = trained.sample(f1, torch.full((need,), float(theta)), gen)  # one map for all: embedded once
        planars += [p for p in batch if p.any()]
    paths = _order(trained, planars[:n], f1, theta, rng, longest)
    return [Generated(planar, path, to_trajectory(path, region, city, theta, altitude, rng,
                                                  f"state-{region.name}-{'high' if theta else 'low'}-{k:05d}"))
            for k, (planar, path) in enumerate(zip(tqdm(planars[:n], desc="reconstructing", unit="flight",
                                                        disable=not progress), paths))]


def _order(trained, planars: list[np.ndarray], f1: torch.Tensor, theta: int, rng: np.random.Generator,
           longest: bool) -> list[np.ndarray]:
    """Each projection's waypoint order: the candidates of every projection are scored by M^T
    together, the best per projection kept."""
    if longest:
        return [reconstruct(p, rng, longest=True) for p in planars]
    cands = [candidates(p, rng) for p in planars]
    flat = [c for cs in cands for c in cs]
    if not flat:
        return [np.zeros((0, 2), int) for _ in planars]
    prob = threat_of_paths(trained, flat, f1)
    prob = prob if theta == 1 else 1 - prob
    out, at = [], 0
    for cs in cands:
        out.append(cs[int(np.argmax(prob[at:at + len(cs)]))] if cs else np.zeros((0, 2), int))
        at += len(cs)
    return out


def threat_of_paths(trained, paths: list[np.ndarray], f1: torch.Tensor) -> np.ndarray:
    """M^T's P(threatening) of each path's image over the one map ``f1``: on the CPU by
    ``ThreatOverMap`` (the map's activations once, each path's sparse change to them; ~15x the
    dense forward on reconstruction's short walks), on another device densely."""
    if trained.device == "cpu":
        return ThreatOverMap(trained.threat, f1).probability(paths)
    return trained.threat_probability(np.stack([path_image(p) for p in paths]), f1.expand(len(paths), -1, -1, -1))


def png_bytes(planar: np.ndarray) -> bytes:
    """A 128x128 RGB PNG, white waypoints on black, as the released real projections."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray((np.asarray(planar, bool) * 255).astype(np.uint8)).convert("RGB").save(buf, format="PNG")
    return buf.getvalue()


def write_generated(out: Path, flights: list[Generated]) -> Path:
    """``out/planar/NNNNN.png`` per flight and ``out/trajectories.csv`` (DEWS's format), atomically."""
    import pandas as pd

    from engine import write_atomically

    out = Path(out)
    (out / "planar").mkdir(parents=True, exist_ok=True)
    for k, g in enumerate(flights):
        write_atomically(out / "planar" / f"{k:05d}.png", png_bytes(g.planar))
    frame = pd.concat([g.trajectory.to_frame() for g in flights]) if flights else pd.DataFrame()
    write_text(out / "trajectories.csv", frame.to_csv(index=False))
    return out / "trajectories.csv"
