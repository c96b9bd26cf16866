"""Where a run's time history goes: arrays in memory, or .npy files on disk written chunk by chunk.

The metrics never depend on it: the core folds every step into running extremes (core.Extremes).
`solver.record_every` keeps every n-th step; `solver.history: stream` writes the kept rows to the folder
`solver.history_path` as the run goes, holding one chunk (solver.CHUNK_STEPS steps) in memory, so a pass
of any length runs in bounded memory. The folder (numpy alone opens every file):

    t.npy, deck_deflection.npy, deck_acceleration.npy, wheel_loads.npy, rail_deflection.npy,
    body_acceleration.npy, wheel_x.npy     (n_t, ...) float64, rows appended as the run goes
    deck_x.npy, static_loads.npy, wheel_names.npy    written at the start
    static_deck_envelope.npy               written when the run completes
    history.json                           status, rows_written, steps_written, units, metrics; rewritten
                                           after each chunk is on disk, so it never claims more than is there

Each row file's header is written first, for the whole pass: while the run goes (or after a kill -9) a
file is shorter than its header says and np.load refuses it, and `load_history(folder, partial=True)` reads
the rows history.json vouches for. A run that stops (Ctrl-C, SIGTERM, an error, a full disk) cuts every
file to the rows written to all of them and rewrites the headers to that count, so each file loads as
what it holds, and history.json says "incomplete" with the reason. Room for that last bookkeeping is held
back in `.reserve` while the run writes, as the bags do (bagfiles/folders.py).
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..atomic_files import write_atomic
from .available_memory import available_memory_bytes
from .errors import ConfigError, HistoryError
from .result import RunResult
from .validity import check_finite_arrays

if TYPE_CHECKING:
    from .system import System

__all__ = ["MEMORY", "STREAM", "NO_HISTORY", "MemoryHistory", "MetricsOnly", "StreamHistory", "open_history",
           "load_history", "remove_history", "allocate", "STATE_FILE"]
MEMORY, STREAM = "memory", "stream"  # the choices of solver.history
NO_HISTORY = "none"  # solver.run's choice for runs whose history nobody reads
STATE_FILE = "history.json"
RESERVE_FILE = ".reserve"
RESERVE_BYTES = 256 * 1024  # room to cut the files and rewrite history.json once the disk is full
FORMAT = "trainbridge_ros time history 1"
RUNNING, COMPLETE, INCOMPLETE = "running", "complete", "incomplete"
HEADER_BYTES = 128  # .npy 1.0 header padded to one length, so it is rewritten in place for any row count
PAGE_BYTES = 4096  # per-file allowance in the free-space check (file systems allocate whole blocks)
DTYPE = np.dtype("<f8")
# RunResult field, core record buffer (None: from t), unit
ROWS = (("t", "t", "s"), ("deck_deflection", "deck", "m"), ("deck_acceleration", "deck_acc", "m/s^2"),
        ("wheel_loads", "p", "N"), ("rail_deflection", "rail", "m"), ("body_acceleration", "body_acc", "m/s^2"),
        ("wheel_x", None, "m"))
CONSTANTS = ("deck_x", "static_loads", "wheel_names", "static_deck_envelope")
PATH_KEY = "solver.history_path"


def allocate(system: System, n_rec: int) -> dict[str, np.ndarray]:
    """Record buffers of the core for n_rec rows, by core name."""
    nd, nw, nb = len(system.structure.deck_nodes), system.vehicle.n_wheels, len(system.vehicle.body_dofs)
    return {"t": np.zeros(n_rec), "deck": np.zeros((n_rec, nd)), "deck_acc": np.zeros((n_rec, nd)),
            "p": np.zeros((n_rec, nw)), "rail": np.zeros((n_rec, nw)), "body_acc": np.zeros((n_rec, nb))}


def row_columns(system: System) -> dict[str, int]:
    """Values per row of each recorded quantity (0: t, a 1-D array)."""
    nd, nw, nb = len(system.structure.deck_nodes), system.vehicle.n_wheels, len(system.vehicle.body_dofs)
    return {"t": 0, "deck_deflection": nd, "deck_acceleration": nd, "wheel_loads": nw, "rail_deflection": nw,
            "body_acceleration": nb, "wheel_x": nw}


def row_bytes(columns: dict[str, int]) -> int:
    """Bytes of one kept row of these quantities (row_columns), every value a float64."""
    return DTYPE.itemsize * sum(max(n, 1) for n in columns.values())


def shape(n_rows: int, columns: int) -> tuple[int, ...]:
    return (n_rows,) if columns == 0 else (n_rows, columns)


def rows_of(system: System, out: dict[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
    """The first n recorded rows by RunResult field, with the wheel positions at their times."""
    rows = {name: out[buffer][:n] for name, buffer, _ in ROWS if buffer}
    rows["wheel_x"] = system.wheel_x(rows["t"])
    return rows


class MemoryHistory:
    """Every kept row in arrays sized for the whole pass (n_steps // solver.record_every rows)."""

    def __init__(self, system: System) -> None:
        self.system = system
        n_rows = system.n_steps // system.scenario["solver.record_every"]
        check_memory(system, n_rows * row_bytes(row_columns(system)))
        self.out = allocate(system, n_rows)
        self.rows = 0

    def buffers(self, n_steps: int) -> tuple[dict[str, np.ndarray], int]:
        """Where the core records the next n_steps, and the row it starts at."""
        return self.out, self.rows

    def commit(self, next_row: int, steps_done: int) -> None:
        self.rows = next_row

    def arrays(self) -> dict[str, np.ndarray]:
        return rows_of(self.system, self.out, self.rows)

    def complete(self, result: RunResult) -> None:
        """Nothing to finish: the arrays are the result."""

    def __enter__(self) -> MemoryHistory:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


class MetricsOnly(MemoryHistory):
    """One chunk of rows at a time, each checked finite, none kept: for runs whose history nobody reads."""

    def __init__(self, system: System, chunk_steps: int) -> None:
        self.system = system
        self.every = system.scenario["solver.record_every"]
        self.out = allocate(system, chunk_steps // self.every + 1)  # a chunk records at most this many rows
        self.rows = self.steps = 0

    def buffers(self, n_steps: int) -> tuple[dict[str, np.ndarray], int]:
        return self.out, 0

    def commit(self, next_row: int, steps_done: int) -> None:
        """Check the chunk's rows (a NaN or an infinity is a SolverError) and pass them on."""
        rows = rows_of(self.system, self.out, next_row)
        check_finite_arrays(rows)
        self.keep(rows, steps_done)

    def keep(self, rows: dict[str, np.ndarray], steps_done: int) -> None:
        """Count them, keep nothing."""
        self.rows += len(rows["t"])
        self.steps = steps_done

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: np.zeros(shape(0, n)) for name, n in row_columns(self.system).items()}


class StreamHistory(MetricsOnly):
    """Rows appended to .npy files in `folder` chunk by chunk; history.json, rewritten last, says how far."""

    def __init__(self, system: System, folder: Path, overwrite: bool, chunk_steps: int) -> None:
        super().__init__(system, chunk_steps)
        self.folder = folder
        self.columns = row_columns(system)
        self.n_rows = system.n_steps // self.every
        self.status, self.error = RUNNING, None
        self.files: dict[str, Any] = {}
        check_target(folder, overwrite, self.bytes_needed())
        self.start()

    def bytes_needed(self) -> int:
        rows = HEADER_BYTES * len(self.columns) + self.n_rows * row_bytes(self.columns)
        names = sum(len(s) for s in self.system.vehicle.wheel_names) * 4 + 4096
        return rows + names + RESERVE_BYTES + PAGE_BYTES * (len(self.columns) + len(CONSTANTS) + 2)

    def path(self, name: str) -> Path:
        return self.folder / f"{name}.npy"

    def start(self) -> None:
        """Empty folder, reserve, constants, the row files' headers for the whole pass, history.json."""
        remove_history(self.folder, keep_folder=True)
        veh, st = self.system.vehicle, self.system.structure
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            with open(self.folder / RESERVE_FILE, "wb") as fh:
                fh.write(bytes(RESERVE_BYTES))
            for name, value in (("deck_x", st.deck_x), ("static_loads", veh.static_loads),
                                ("wheel_names", np.array(veh.wheel_names, dtype=str))):
                np.save(self.path(name), value)
            for name, n in self.columns.items():
                self.files[name] = open(self.path(name), "wb")  # noqa: SIM115 - open for the whole run
                self.files[name].write(npy_header(shape(self.n_rows, n)))
            self.write_state()
        except OSError as exc:
            raise self.failed(exc) from exc

    def keep(self, rows: dict[str, np.ndarray], steps_done: int) -> None:
        """Append the rows to every file, then say so in history.json (a full disk: cut back, HistoryError)."""
        try:
            for name, values in rows.items():
                where = self.path(name)
                self.files[name].write(np.ascontiguousarray(values, DTYPE).data)
                self.files[name].flush()
        except OSError as exc:
            raise self.failed(exc, where) from exc
        super().keep(rows, steps_done)
        try:
            self.write_state()
        except OSError as exc:
            raise self.failed(exc, self.folder / STATE_FILE) from exc

    def arrays(self) -> dict[str, np.ndarray]:
        """The rows, memory-mapped read-only from the closed files."""
        self.close_files()
        return {name: read_rows(self.path(name), self.rows, n) for name, n in self.columns.items()}

    def complete(self, result: RunResult) -> None:
        """The static envelope and the metrics, then history.json says complete; the reserve is freed."""
        check_finite_arrays(result.metrics)
        try:
            np.save(self.path("static_deck_envelope"), result.static_deck_envelope)
            self.status = COMPLETE
            self.write_state(result.metrics, durable=True)
        except OSError as exc:
            self.status = RUNNING
            raise self.failed(exc) from exc
        (self.folder / RESERVE_FILE).unlink(missing_ok=True)

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        if exc is not None and self.status == RUNNING:
            why = "interrupted (Ctrl-C or SIGTERM)" if isinstance(exc, KeyboardInterrupt) else str(exc)
            self.stop(why or type(exc).__name__)

    def failed(self, exc: OSError, where: Path | None = None) -> HistoryError:
        """Stop (cut back to the rows on every file, mark incomplete) and say which file failed and what is kept."""
        where = exc.filename or where or self.folder
        reason = f"{exc.strerror or exc} writing {where}"
        self.stop(reason)
        return HistoryError(f"time history: {reason}; stopped the run and kept {self.rows:,} of {self.n_rows:,} "
                            f"rows (t <= {self.last_time():.4f} s), marked incomplete in {self.folder / STATE_FILE}")

    def last_time(self) -> float:
        return self.rows * self.every * self.system.dt

    def stop(self, reason: str) -> None:
        """Every file cut to the rows written to all of them, headers saying so, history.json incomplete."""
        self.status, self.error = INCOMPLETE, reason
        for fh in self.files.values():
            try:
                fh.close()
            except OSError:
                pass  # its unflushed tail is cut off below anyway
        self.files = {}
        (self.folder / RESERVE_FILE).unlink(missing_ok=True)
        try:
            for name, n in self.columns.items():
                path = self.path(name)
                if path.exists():
                    os.truncate(path, HEADER_BYTES + DTYPE.itemsize * self.rows * max(n, 1))
                    with open(path, "r+b") as fh:
                        fh.write(npy_header(shape(self.rows, n)))
            self.write_state(durable=True)
        except OSError:
            pass  # history.json still holds the last rows_written it vouched for: load_history(partial=True)

    def close_files(self) -> None:
        for fh in self.files.values():
            fh.close()
        self.files = {}

    def write_state(self, metrics: dict[str, Any] | None = None, durable: bool = False) -> None:
        sc, system = self.system.scenario, self.system
        state = {"format": FORMAT, "status": self.status, "complete": self.status == COMPLETE,
                 "rows_written": self.rows, "rows_expected": self.n_rows,
                 "steps_written": self.steps,
                 "steps_expected": system.n_steps, "record_every": self.every, "time_step_s": system.dt,
                 "writer_pid": os.getpid() if self.status == RUNNING else None, "error": self.error,
                 "scenario": sc["scenario.name"], "speed_kmh": sc["train.speed_kmh"],
                 "header_bytes": HEADER_BYTES,
                 "rows": {name: {"file": self.path(name).name, "columns": self.columns[name], "unit": unit}
                          for name, _, unit in ROWS},
                 "constants": {name: f"{name}.npy" for name in CONSTANTS}, "metrics": metrics}
        replace_json(self.folder / STATE_FILE, state, durable)


def npy_header(array_shape: tuple[int, ...]) -> bytes:
    """A .npy 1.0 header for float64 rows of `array_shape`, padded to HEADER_BYTES."""
    text = repr({"descr": DTYPE.str, "fortran_order": False, "shape": array_shape})
    body = text.ljust(HEADER_BYTES - 10 - 1).encode("latin1") + b"\n"
    if len(body) != HEADER_BYTES - 10:
        raise ValueError(f"shape {array_shape} does not fit a {HEADER_BYTES}-byte .npy header")
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(body)) + body


def replace_json(path: Path, state: dict[str, Any], durable: bool) -> None:
    """Write `state` beside `path` and rename it over, so a reader sees the old or the new state, never half."""
    write_atomic(path, json.dumps(state, indent=1, allow_nan=False), durable)


def read_rows(path: Path, n_rows: int, columns: int) -> np.ndarray:
    """The first n_rows of a row file, memory-mapped read-only (not read until indexed)."""
    want = shape(n_rows, columns)
    need = HEADER_BYTES + DTYPE.itemsize * int(np.prod(want))
    size = path.stat().st_size if path.exists() else -1
    if size < need:
        raise HistoryError(f"{path}: {size if size >= 0 else 'missing'} bytes, fewer than the {need} bytes of the "
                           f"{n_rows:,} rows history.json says were written")
    if n_rows == 0:
        return np.zeros(want)
    return np.memmap(path, dtype=DTYPE, mode="r", offset=HEADER_BYTES, shape=want)


def read_state(folder: Path) -> dict[str, Any]:
    path = Path(folder) / STATE_FILE
    try:
        state = json.loads(path.read_text())
    except FileNotFoundError:
        raise HistoryError(f"{folder}: not a time-history folder (no {STATE_FILE})") from None
    except json.JSONDecodeError as exc:
        raise HistoryError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise HistoryError(f"{path}: not a time history of format {FORMAT!r}")
    return state


def load_history(folder: str | os.PathLike, partial: bool = False) -> RunResult:
    """A streamed run's RunResult, its rows memory-mapped (read from disk only where indexed).

    Args:
        partial: also read a history that did not complete (its rows_written rows; metrics empty).

    Raises:
        HistoryError: not a time-history folder, files shorter than history.json says, or incomplete
            without `partial`.
    """
    folder = Path(folder)
    state = read_state(folder)
    if state["status"] != COMPLETE and not partial:
        raise HistoryError(f"{folder}: time history {state['status']} ({state['rows_written']:,} of "
                           f"{state['rows_expected']:,} rows; {state['error'] or 'its writer did not finish'}); "
                           "load_history(folder, partial=True) reads the rows written")
    rows = {name: read_rows(folder / spec["file"], state["rows_written"], spec["columns"])
            for name, spec in state["rows"].items()}
    const = {name: np.load(folder / file) if (folder / file).exists() else np.zeros(0)
             for name, file in state["constants"].items()}
    return RunResult(**rows, deck_x=const["deck_x"], static_loads=const["static_loads"],
                     static_deck_envelope=const["static_deck_envelope"],
                     wheel_names=[str(s) for s in const["wheel_names"]], metrics=state["metrics"] or {})


def history_files(folder: Path) -> list[Path]:
    """Every file a time history in `folder` may hold."""
    names = [f"{name}.npy" for name, _, _ in ROWS] + [f"{name}.npy" for name in CONSTANTS]
    return [folder / n for n in (*names, STATE_FILE, RESERVE_FILE, f".{STATE_FILE}.tmp")]


def remove_history(folder: Path, keep_folder: bool = False) -> None:
    """Delete a time history's files in `folder` (nothing else), and the folder when it is left empty."""
    for path in history_files(folder):
        path.unlink(missing_ok=True)
    if not keep_folder and folder.is_dir() and not any(folder.iterdir()):
        folder.rmdir()


def writer_alive(state: dict[str, Any]) -> int | None:
    """The pid of another live process still writing this history, if any."""
    pid = state.get("writer_pid")
    if state.get("status") != RUNNING or not isinstance(pid, int) or pid == os.getpid():
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except PermissionError:
        return pid
    return pid


def check_target(folder: Path, overwrite: bool, need_bytes: int) -> None:
    """ConfigError unless the history can be written to `folder`: a new, empty or replaceable history folder
    (solver.history_overwrite), on a writable disk with room for the whole history."""
    if folder.exists() and not folder.is_dir():
        raise ConfigError(PATH_KEY, str(folder), "a folder for the streamed time history, but it is a file")
    freed = 0
    if folder.is_dir() and any(folder.iterdir()):
        ours = set(history_files(folder))
        others = sorted(p.name for p in folder.iterdir() if p not in ours)
        if others or not (folder / STATE_FILE).is_file():
            raise ConfigError(PATH_KEY, str(folder), "a new or empty folder, or one holding only a time history "
                              f"(it holds {', '.join(others[:3]) or 'no ' + STATE_FILE})")
        if not overwrite:
            raise ConfigError(PATH_KEY, str(folder), "a folder without a time history (it holds one: set "
                              "solver.history_overwrite: true to replace it, or choose another folder)")
        try:
            pid = writer_alive(read_state(folder))
        except HistoryError:
            pid = None
        if pid is not None:
            raise ConfigError(PATH_KEY, str(folder), f"a folder no other run is writing (process {pid} is)")
        freed = sum(p.stat().st_size for p in ours if p.exists())
    base = next(p for p in [folder, *folder.absolute().parents] if p.exists())
    if not base.is_dir():
        raise ConfigError(PATH_KEY, str(folder), f"a folder that can be created ({base} is a file)")
    if not os.access(base, os.W_OK | os.X_OK):
        raise ConfigError(PATH_KEY, str(folder), f"a writable folder ({base} is read-only)")
    fs = os.statvfs(base)
    free = fs.f_bavail * fs.f_frsize + freed
    if need_bytes > free:
        raise ConfigError(PATH_KEY, str(folder), f"a disk with room for the history: it needs {need_bytes / 1e6:.1f} "
                          f"MB, {free / 1e6:.1f} MB are free there; keep fewer rows (solver.record_every) or "
                          "choose another disk")


def check_memory(system: System, need_bytes: int) -> None:
    """Refuse, before any step, a history kept in memory that the machine cannot hold: numpy's zeroed arrays
    are committed only as the rows are written, so it would otherwise fail (or be killed) part-way through."""
    free = available_memory_bytes()
    if free is None or need_bytes <= free:
        return
    every = system.scenario["solver.record_every"]
    raise ConfigError("solver.history", MEMORY, f"a history this machine can hold: one row every {every} of "
                      f"{system.n_steps} steps kept in memory needs {need_bytes / 1e6:.0f} MB, {free / 1e6:.0f} MB "
                      f"are available; keep fewer rows (solver.record_every >= {every * -(-need_bytes // free)}) "
                      "or stream them to disk (solver.history: stream)", system.scenario.source)


def open_history(system: System, chunk_steps: int, choice: str | None = None) -> MemoryHistory:
    """The recorder of `choice` (None: the scenario's solver.history, default memory; NO_HISTORY: rows
    checked, none kept); a stream's folder is checked and prepared here, before any step."""
    sc = system.scenario
    choice = choice or sc.get("solver.history", MEMORY)
    if choice == NO_HISTORY:
        return MetricsOnly(system, chunk_steps)
    if choice == MEMORY:
        return MemoryHistory(system)
    return StreamHistory(system, Path(sc[PATH_KEY]), sc.get("solver.history_overwrite", False), chunk_steps)
