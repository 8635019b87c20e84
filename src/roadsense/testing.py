"""Helpers for the tests and benchmarks: a clean copy of the project, and the real binaries run in it.
(Only meaningful in a source checkout with the package installed editable.)"""

import contextlib
import csv
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("VIRTUAL_ENV", REPO / ".venv")) / "bin"


def copy_project(dest: Path, params: Path | None = None) -> Path:
    """A clean copy of the project (tracked + untracked-but-not-ignored files) as its own git repo; `params`:
    the params.yaml it gets instead of the checkout's (the tests' own, so a user's edit changes no test)."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=REPO, check=True,
                           capture_output=True, text=True).stdout.split("\0")
    for rel in filter(None, files):
        src = REPO / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    if params is not None:
        shutil.copy2(params, dest / "params.yaml")
    git = ["git", "-c", "user.email=t@t", "-c", "user.name=t"]
    subprocess.run(git + ["init", "-q"], cwd=dest, check=True)
    subprocess.run(git + ["add", "-A"], cwd=dest, check=True)
    subprocess.run(git + ["commit", "-qm", "copy"], cwd=dest, check=True)
    return dest


def copy_kernel_cache(src_root: Path, dest_root: Path) -> int:
    """Copy the numba cache files (`src/**/__pycache__/*.nbi|*.nbc`, git-ignored) of one project copy into another's
    src/, each by temp file and rename (a running stage may be reading them); how many. numba keys a cache on its
    source file's mtime and size, which copy_project keeps, so a copy made from an unchanged checkout loads the
    kernels instead of compiling them (cold, the tiny DAG's ga@asphalt took 18.6 s and baselines@asphalt 29.4 s,
    against 1.4-2 s warm: docs/benchmarks.md); a stale file is recompiled as numba would anyway. Not io.atomic_path:
    it clears the path's other temps, and here two workers (and numba itself) may write the same file at once."""
    n = 0
    for src in sorted((Path(src_root) / "src").glob("**/__pycache__/*.nb[ic]")):
        dest = Path(dest_root) / src.relative_to(src_root)
        if dest.parent.parent.is_dir():  # the package exists in the copy
            dest.parent.mkdir(exist_ok=True)
            tmp = dest.with_name(f".{dest.name}.{os.getpid()}.tmp")
            shutil.copy2(src, tmp)
            os.replace(tmp, dest)
            n += 1
    return n


def project_env(cwd, env=None) -> dict[str, str]:
    """The environment for the venv's binaries run in project copy `cwd`: root pointed there, venv first
    on PATH, and the copy's own src/ first on PYTHONPATH. (The venv's editable install points at this
    checkout, so without it an edit here would change a copy's run half-way through: its Snakefile and
    stages import roadsense.)"""
    src = Path(cwd) / "src"
    pythonpath = os.pathsep.join(filter(None, [str(src) if src.is_dir() else "", os.environ.get("PYTHONPATH", "")]))
    return {**os.environ, "ROADSENSE_ROOT": str(cwd), "PATH": f"{BIN}:{os.environ['PATH']}",
            "PYTHONPATH": pythonpath, **(env or {})}


def run(cmd, cwd, env=None, check=True, timeout=900):
    """Run a real binary from the venv in project copy `cwd` (environment: `project_env`)."""
    proc = subprocess.run(cmd, cwd=cwd, env=project_env(cwd, env), capture_output=True, text=True, timeout=timeout)
    if check and proc.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, cmd))} failed ({proc.returncode}):\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}")
    return proc


@contextlib.contextmanager
def temp_project(prefix: str, keep: bool = False):
    """A clean copy of the project in a temp dir with its own MLflow store: yields (project, env);
    removed afterwards unless `keep` (then its path is printed)."""
    tmp = Path(tempfile.mkdtemp(prefix=prefix))
    project = copy_project(tmp / "project")
    try:
        yield project, {"MLFLOW_TRACKING_URI": f"sqlite:///{project / 'mlflow.db'}"}
    finally:
        if keep:
            print(f"kept the project copy: {project}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@contextlib.contextmanager
def mlflow_server(backend_uri: str, cwd: Path, timeout: float = 240):
    """A real `mlflow server` on a free 127.0.0.1 port (artifacts proxied into cwd/mlartifacts, its log in
    cwd/mlflow-server.log): yields its URL once /health answers; its process group is stopped afterwards."""
    port, log_path = free_port(), Path(cwd) / "mlflow-server.log"
    with open(log_path, "w") as log:
        server = subprocess.Popen([str(BIN / "mlflow"), "server", "--backend-store-uri", backend_uri, "--host", "127.0.0.1",
                                   "--port", str(port), "--workers", "1"], cwd=cwd, stdout=log, stderr=subprocess.STDOUT,
                                  start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        t0 = time.time()
        while True:
            try:
                with urllib.request.urlopen(f"{url}/health", timeout=5):
                    break
            except OSError:
                if server.poll() is not None or time.time() - t0 > timeout:
                    why = f"exited ({server.returncode})" if server.poll() is not None else f"no answer in {timeout:.0f} s"
                    raise AssertionError(f"mlflow server on port {port}: {why}; log: {log_path}")
                time.sleep(0.5)
        yield url
    finally:
        os.killpg(server.pid, signal.SIGTERM)   # its workers and job consumers share the group
        try:
            server.wait(60)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)
            server.wait()


def write_photo_folder(root: Path, names=("asphalt", "concrete", "gravel", "cobblestone"), per_class: int = 4,
                       seed: int = 100) -> Path:
    """The generator's images written as a user's photo folder root/<class>/ under OSM-style class names
    (class k shows road k of asphalt, cement, gravel, pebble): PNG and JPEG, odd sizes, not square."""
    import cv2

    from .vision import synth

    for c, name in enumerate(names):
        (root / name).mkdir(parents=True, exist_ok=True)
        road = synth.ROAD_TYPES[c % 4]
        for k in range(per_class):
            img = synth.generate_image(road, 48 + 7 * k, seed=seed + k)[..., ::-1]
            assert cv2.imwrite(str(root / name / f"{k}{'.jpg' if k % 2 else '.png'}"), img[: 40 + k])
    return root


def _crg_height(u, v, amplitude_m: float):
    import numpy as np

    return amplitude_m * (1 + 0.2 * v) * np.sin(2 * np.pi * u / 5.0) + 0.002 * v


def crg_road_heights(distance_m, lateral_m: float, length_m: float = 60.0, amplitude_m: float = 0.01):
    """What the road stage makes of write_crg_road's file at `lateral_m`, at `distance_m`: the long section there,
    detrended over the file's whole length (roads/measured.prepared)."""
    import numpy as np

    u = np.arange(0.0, length_m + 1e-9, 0.05)
    z = _crg_height(u, lateral_m, amplitude_m)
    return np.interp(distance_m, u, z - np.polyval(np.polyfit(u, z, 1), u))


def write_crg_road(path: Path, fmt: str = "KRBI", length_m: float = 60.0, amplitude_m: float = 0.01) -> Path:
    """An OpenCRG road written with pyopencrg: a 5 m sine along it (u, 0.05 m steps) of `amplitude_m` x (1 + 0.2 v),
    and a cross slope of 2 mm per m of v (3 m wide, 0.5 m steps), so the wheel track's lateral offset shows in the
    heights (in the sine's amplitude too, which the road stage's detrending keeps)."""
    import pyopencrg

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    pyopencrg.generate.from_function(lambda u, v: _crg_height(u, v, amplitude_m), length_m, 3.0, 0.05, 0.5).save(
        str(path), fmt=fmt)
    return Path(path)


def stage_benchmarks(project: Path, since: float = 0.0) -> dict[str, tuple[float, str]]:
    """Snakemake's benchmark file per job written at or after `since`: {job: (wall s, max RSS MB)}."""
    out = {}
    for tsv in sorted((project / "results/benchmarks").rglob("*.tsv")):
        if tsv.stat().st_mtime >= since:
            rec = _benchmark(tsv)
            out[str(tsv.relative_to(project / "results/benchmarks"))[:-4]] = (float(rec["s"]), rec["max_rss"])
    return out


def _benchmark(tsv: Path) -> dict[str, str]:
    with open(tsv) as fh:
        return next(csv.DictReader(fh, delimiter="\t"))


def schedule(project: Path, cfg) -> dict[str, dict]:
    """{job: start, end, wall, cpu, rss, deps} for every job with a benchmark file; job names as the files' paths
    under results/benchmarks (`ga/gravel`); deps: the jobs whose outputs it reads (the registry's deps). cpu is
    the stage's own figure from its log (results/logs/<job>.log, threads.cpu_report) where it wrote one, else
    the benchmark file's sampled one, which misses what ran after its last sample."""
    from . import dag, threads

    roads, stages = list(cfg.roads), dag.active_stages(cfg)
    items = [(s, r, s.name + (f"/{r}" if r else "")) for s in stages.values() for r in (roads if s.per_road else [None])]
    maker = {out: job for s, r, job in items for out in s.out_paths(roads, r)}
    jobs = {}
    for s, r, job in items:
        tsv = project / "results/benchmarks" / f"{job}.tsv"
        if not tsv.is_file():
            continue
        rec = _benchmark(tsv)
        end, wall = tsv.stat().st_mtime, float(rec["s"])
        log = project / "results/logs" / f"{job}.log"
        cpu = threads.logged_cpu(log.read_text(errors="replace")) if log.is_file() else None
        jobs[job] = {"start": end - wall, "end": end, "wall": wall,
                     "cpu": float(rec["cpu_time"]) if cpu is None else cpu,
                     "rss": rec["max_rss"], "deps": {maker[d] for d in dag._expand(s.deps, roads, r) if d in maker}}
    for job in jobs.values():
        job["deps"] &= set(jobs)
    return jobs


def critical_path(jobs: dict[str, dict]) -> tuple[float, list[str]]:
    """The longest chain of jobs by wall (each job after the ones it reads): (its length in s, its jobs in order)."""
    memo: dict[str, tuple[float, list[str]]] = {}

    def longest(job):
        if job not in memo:
            before = max((longest(d) for d in jobs[job]["deps"]), default=(0.0, []))
            memo[job] = (before[0] + jobs[job]["wall"], before[1] + [job])
        return memo[job]

    return max((longest(j) for j in jobs), default=(0.0, []))


