"""HDF5 run files (layout in ``docs/interfaces.md``) and the XDMF index that ParaView opens.

The writer appends to resizable datasets and flushes after every chunk, so a run that is killed
or fails leaves every frame and probe sample written before the last flush readable. The XDMF
file beside it references the HDF5 datasets by hyperslab (no data copied): open ``RUN.xdmf`` in
ParaView with the "Xdmf3 Reader" (or "XDMF Reader") to see particles coloured by pressure.
"""
from __future__ import annotations

import dataclasses
import json
import os
from typing import Any

import h5py
import numpy as np

from .state import KIND_NAMES

FORMAT = "jaxmps-run"
FORMAT_VERSION = 1


class RunFileError(ValueError):
    """A file that is missing, unreadable, truncated or not a jaxmps run file."""


@dataclasses.dataclass
class Run:
    """A finished (or failed) run, in memory.

    Attributes:
      case, model: names. settings: every configuration value.
      probes: name -> (time (T,) s, value (T,) or (T, k)).
      probe_info: name -> {"units": ..., "description": ...}.
      diagnostics: name -> (T,) per-step solver diagnostics (cg_iterations, ...).
      frames: "time" (F,), "position" (F, N, 2), "velocity", "pressure" (F, N), "active",
        "surface" (F, N); may be empty when frames were not kept.
      kind: (N,) int8 particle kinds.
      summary: wall time, steps, status and other run facts.
      path: the run file, if any. state: the final ParticleState (None when loaded from file).
    """

    case: str
    model: str
    settings: dict[str, Any]
    probes: dict[str, tuple[np.ndarray, np.ndarray]]
    probe_info: dict[str, dict[str, str]]
    diagnostics: dict[str, np.ndarray]
    frames: dict[str, np.ndarray]
    kind: np.ndarray
    summary: dict[str, Any]
    path: str | None = None
    state: Any = None


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.ndarray, tuple)):
        return list(o)
    return str(o)


class RunWriter:
    """Incremental writer of one run file (context manager)."""

    def __init__(self, path: str, *, case: str, model: str, settings: dict, kind: np.ndarray,
                 probe_info: dict[str, dict[str, str]], dx: float, dt: float, t_end: float,
                 version: str):
        self.path = path
        self.f = h5py.File(path, "w")
        a = self.f.attrs
        a["format"], a["format_version"], a["jaxmps_version"] = FORMAT, FORMAT_VERSION, version
        a["case"], a["model"] = case, model
        a["dx"], a["dt"], a["t_end"] = dx, dt, t_end
        a["config"] = json.dumps(settings, default=_json_default, sort_keys=True)
        a["complete"] = False
        k = self.f.create_dataset("particles/kind", data=np.asarray(kind, np.int8))
        k.attrs["names"] = json.dumps({str(i): n for i, n in KIND_NAMES.items()})
        n = len(kind)
        fr = self.f.create_group("frames")
        fr.create_dataset("time", (0,), "f8", maxshape=(None,), chunks=(64,))
        for name, shape, dt_ in [("position", (n, 2), "f8"), ("velocity", (n, 2), "f8"),
                                 ("pressure", (n,), "f8"), ("active", (n,), "bool"),
                                 ("surface", (n,), "i1")]:
            fr.create_dataset(name, (0,) + shape, dt_, maxshape=(None,) + shape,
                              chunks=(1,) + shape)
        fr["position"].attrs["units"] = "m"
        fr["velocity"].attrs["units"] = "m/s"
        fr["pressure"].attrs["units"] = "Pa"
        fr["surface"].attrs["names"] = json.dumps({"0": "inner", "1": "surface", "2": "ignored"})
        self.probe_info = probe_info
        self.f.create_group("probes")
        self.f.create_group("diagnostics")
        self.f.flush()

    @staticmethod
    def _append(ds, values):
        values = np.asarray(values)
        n0 = ds.shape[0]
        ds.resize(n0 + values.shape[0], axis=0)
        ds[n0:] = values

    def add_frame(self, time, position, velocity, pressure, active, surface) -> None:
        fr = self.f["frames"]
        self._append(fr["time"], [time])
        for name, v in [("position", position), ("velocity", velocity), ("pressure", pressure),
                        ("active", active), ("surface", surface)]:
            self._append(fr[name], np.asarray(v)[None])

    def add_samples(self, time: np.ndarray, probes: dict[str, np.ndarray],
                    diagnostics: dict[str, np.ndarray]) -> None:
        for name, v in probes.items():
            v = np.asarray(v, np.float64)
            if name not in self.f["probes"]:
                g = self.f["probes"].create_group(name)
                g.create_dataset("time", (0,), "f8", maxshape=(None,), chunks=(1024,))
                g.create_dataset("value", (0,) + v.shape[1:], "f8",
                                 maxshape=(None,) + v.shape[1:], chunks=(1024,) + v.shape[1:])
                for k, text in self.probe_info.get(name, {}).items():
                    g.attrs[k] = text
            self._append(self.f["probes"][name]["time"], time)
            self._append(self.f["probes"][name]["value"], v)
        for name, v in diagnostics.items():
            v = np.asarray(v)
            if name not in self.f["diagnostics"]:
                self.f["diagnostics"].create_dataset(name, (0,), v.dtype, maxshape=(None,),
                                                     chunks=(1024,))
            self._append(self.f["diagnostics"][name], v)

    def flush(self) -> None:
        self.f.flush()
        write_xdmf(self.path, self.f)

    def close(self, summary: dict | None = None, complete: bool = True) -> None:
        if summary is not None:
            self.f.attrs["summary"] = json.dumps(summary, default=_json_default)
        self.f.attrs["complete"] = complete
        self.flush()
        self.f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.f.id.valid:
            self.close(complete=False)


def write_xdmf(h5_path: str, f: h5py.File | None = None) -> str:
    """Write ``RUN.xdmf`` next to ``RUN.h5``: a temporal collection of polyvertex grids."""
    own = f is None
    f = f or h5py.File(h5_path, "r")
    try:
        times = np.asarray(f["frames/time"])
        n = f["particles/kind"].shape[0]
        base = os.path.basename(h5_path)
        grids = []

        def slab(ds, i, dims, comp=None):
            shape = f[ds].shape
            if comp is None:
                start = " ".join(["%d" % i] + ["0"] * (len(shape) - 1))
                count = " ".join(["1"] + [str(s) for s in shape[1:]])
                stride = " ".join(["1"] * len(shape))
            else:
                start, stride, count = f"{i} 0 {comp}", "1 1 1", f"1 {n} 1"
            return (f'<DataItem ItemType="HyperSlab" Dimensions="{dims}" Type="HyperSlab">'
                    f'<DataItem Dimensions="3 {len(shape)}" Format="XML">{start} {stride} {count}'
                    f'</DataItem><DataItem Dimensions="{" ".join(map(str, shape))}" '
                    f'NumberType="Float" Precision="8" Format="HDF">{base}:{ds}</DataItem>'
                    f'</DataItem>')

        for i, t in enumerate(times):
            attrs = "".join(
                f'<Attribute Name="{nm}" AttributeType="Scalar" Center="Node">'
                f'{slab(ds, i, n, c)}</Attribute>'
                for nm, ds, c in [("pressure", "/frames/pressure", None),
                                  ("u", "/frames/velocity", 0), ("w", "/frames/velocity", 1)])
            attrs += (f'<Attribute Name="kind" AttributeType="Scalar" Center="Node">'
                      f'<DataItem Dimensions="{n}" NumberType="Char" Format="HDF">'
                      f'{base}:/particles/kind</DataItem></Attribute>')
            grids.append(
                f'<Grid Name="frame{i}" GridType="Uniform"><Time Value="{t:.9g}"/>'
                f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>'
                f'<Geometry GeometryType="XY">{slab("/frames/position", i, f"{n} 2")}</Geometry>'
                f'{attrs}</Grid>')
        xml = ('<?xml version="1.0" ?>\n<Xdmf Version="3.0"><Domain>'
               '<Grid Name="particles" GridType="Collection" CollectionType="Temporal">\n'
               + "\n".join(grids) + "\n</Grid></Domain></Xdmf>\n")
        out = os.path.splitext(h5_path)[0] + ".xdmf"
        tmp = out + ".tmp"
        with open(tmp, "w") as fh:
            fh.write(xml)
        os.replace(tmp, out)  # never a half-written index
        return out
    finally:
        if own:
            f.close()


def load(path: str) -> Run:
    """Read a run file back.

    Raises:
      RunFileError: the file is missing, not HDF5, truncated, or not a jaxmps run file.
    """
    if not os.path.exists(path):
        raise RunFileError(f"run file {path!r} does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise RunFileError(f"{path!r} is not a readable HDF5 file ({e})") from None
    with f:
        if f.attrs.get("format") != FORMAT:
            raise RunFileError(f"{path!r} is not a jaxmps run file (attribute format="
                               f"{f.attrs.get('format')!r}, expected {FORMAT!r})")
        try:
            settings = json.loads(f.attrs["config"])
            probes, info = {}, {}
            for name, g in f["probes"].items():
                probes[name] = (np.asarray(g["time"]), np.asarray(g["value"]))
                info[name] = {k: str(v) for k, v in g.attrs.items()}
            diagnostics = {k: np.asarray(v) for k, v in f["diagnostics"].items()}
            frames = {k: np.asarray(v) for k, v in f["frames"].items()}
            summary = json.loads(f.attrs["summary"]) if "summary" in f.attrs else {}
            summary["complete"] = bool(f.attrs.get("complete", False))
            return Run(case=str(f.attrs["case"]), model=str(f.attrs["model"]), settings=settings,
                       probes=probes, probe_info=info, diagnostics=diagnostics, frames=frames,
                       kind=np.asarray(f["particles/kind"]), summary=summary, path=path)
        except (KeyError, OSError, ValueError) as e:
            raise RunFileError(f"{path!r} is damaged or incomplete ({e})") from None
