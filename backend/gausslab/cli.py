"""The ``gausslab`` command."""

import argparse
import getpass
import json
import os
import signal
import subprocess
import sys
from datetime import UTC, datetime, timedelta
from pathlib import Path

from gausslab.settings import DEFAULT_DATA_DIR


def _migrate(_: argparse.Namespace) -> None:
    from gausslab.migrate import upgrade

    upgrade()
    print("database is at the newest schema")


def _serve(args: argparse.Namespace) -> None:
    import uvicorn

    uvicorn.run("gausslab.app:app", host=args.host, port=args.port, proxy_headers=True)


def worker_command(queues: str, concurrency: int) -> list[str]:
    return [
        sys.executable, "-m", "celery", "-A", "workers.celery_app", "worker",
        "--queues", queues, "--concurrency", str(concurrency), "--loglevel", "INFO",
        "--hostname", f"{queues.split(',')[0]}@%h",
        "--without-gossip", "--without-mingle", "--without-heartbeat",
    ]


def station_queue() -> str:
    from gausslab.settings import get_settings
    from workers.celery_app import station_queue

    return station_queue(get_settings().station_name)


def compute_queues() -> str:
    from workers.celery_app import REPORTS_QUEUE, SOLVE_QUEUE

    return f"{SOLVE_QUEUE},{REPORTS_QUEUE}"


def start_workers() -> list[subprocess.Popen]:
    """A station worker (one task at a time: it owns the instruments) and a compute worker,
    each in a process group of its own (with its pool processes) for stop_workers."""
    return [subprocess.Popen(worker_command(queues, concurrency=n), start_new_session=True)
            for queues, n in ((station_queue(), 1), (compute_queues(), 2))]


def stop_workers(workers: list[subprocess.Popen], *, grace_s: float = 10.0) -> None:
    """Warm shutdown (SIGTERM); a worker still there after ``grace_s`` is killed with its
    pool processes, so that no worker outlives the demo."""
    for worker in workers:
        _signal_group(worker, signal.SIGTERM)
    for worker in workers:
        try:
            worker.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            _signal_group(worker, signal.SIGKILL)
            worker.wait()


def _exit_on_signal(signum: int, _frame: object) -> None:
    raise SystemExit(128 + signum)


def _signal_group(worker: subprocess.Popen, signum: int) -> None:
    try:
        os.killpg(worker.pid, signum)
    except ProcessLookupError:
        pass


def _worker(args: argparse.Namespace) -> None:
    queues = args.queues or f"{station_queue()},{compute_queues()}"
    os.execv(sys.executable, worker_command(queues, args.concurrency))


def _sim(args: argparse.Namespace) -> None:
    from gausslab.settings import get_settings
    from gausslab.sim.lab import run_sim

    descriptor = args.descriptor or get_settings().station_file
    try:
        run_sim(
            descriptor,
            acceleration=args.acceleration,
            seed=args.seed,
            preset=args.preset,
            current_sources=args.current_sources,
            ammeters=args.ammeters,
            fluxgate=args.fluxgate,
        )
    except ValueError as exc:  # a bad option (e.g. an unknown preset), before anything runs
        sys.exit(f"gausslab sim: {exc}")


def _user_create(args: argparse.Namespace) -> None:
    from gausslab.auth.service import create_user
    from gausslab.db import session_scope

    password = getpass.getpass("Password: ") if sys.stdin.isatty() else sys.stdin.readline()
    password = password.rstrip("\r\n")
    try:
        with session_scope() as session:
            user = create_user(session, email=args.email, password=password, role=args.role)
            print(f"created {user.email} ({user.role})")
    except ValueError as exc:
        sys.exit(f"gausslab user create: {exc}")


def _seed(_: argparse.Namespace) -> None:
    from gausslab.db import session_scope
    from gausslab.seed import seed_demo

    with session_scope() as session:
        seed_demo(session)


def _openapi(_: argparse.Namespace) -> None:
    from gausslab.app import create_app

    print(json.dumps(create_app().openapi(), indent=2, sort_keys=True))


#: wall seconds after which the demo's accelerated station time reaches the wall clock
DEMO_CATCH_UP_S = 2 * 3600


def _demo(args: argparse.Namespace) -> None:
    """Everything on one machine: SQLite, a folder broker, a worker, the virtual lab."""
    data_dir = Path(os.environ.setdefault("GAUSSLAB_DATA_DIR", str(DEFAULT_DATA_DIR))).resolve()
    data_dir.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("GAUSSLAB_MODE", "demo")
    os.environ.setdefault("GAUSSLAB_DATABASE_URL", f"sqlite:///{data_dir / 'demo.sqlite'}")
    os.environ.setdefault("GAUSSLAB_BROKER_URL", "filesystem://")

    import uvicorn

    from gausslab.db import session_scope
    from gausslab.migrate import upgrade
    from gausslab.seed import DEMO_COLLEAGUES, DEMO_EMAIL, DEMO_PASSWORD, seed_demo
    from gausslab.settings import get_settings
    from gausslab.sim.lab import VirtualLab

    settings = get_settings()
    upgrade()
    with session_scope() as session:
        seed_demo(session)
    # The thesis's PTB lab: its site noise and coil settling, the coil currents measured as
    # the voltage over shunts (34401A), and a fluxgate for magnetometer calibrations.
    # Station time runs `acceleration` times faster than the wall clock: it starts in the
    # past and meets the wall clock after DEMO_CATCH_UP_S, so that for a demo session the
    # records (and the calibration dates of certificates) are not in the future.
    epoch_sim = datetime.now(UTC) - timedelta(seconds=(args.acceleration - 1) * DEMO_CATCH_UP_S)
    lab = VirtualLab(seed=args.seed, acceleration=args.acceleration, preset="ptb",
                     ammeters="34401a", fluxgate=True, epoch_sim=epoch_sim)
    with lab:
        lab.write_descriptor(settings.station_file)
        workers = start_workers()
        try:
            print(f"\nGausslab demo: http://{args.host}:{args.port}/")
            print(f"log in as {DEMO_EMAIL} / {DEMO_PASSWORD} (technician); to review, sign, "
                  "audit or administer: " + ", ".join(DEMO_COLLEAGUES.values()) + ", same password")
            print(f"virtual lab (PTB Braunbek coils, thesis Tables 9-18) running "
                  f"{args.acceleration:g}x faster than real time\n", flush=True)
            # uvicorn re-raises the SIGTERM it handled once it has shut down; as an exception
            # here it reaches the finally, which stops the workers (in groups of their own)
            signal.signal(signal.SIGTERM, _exit_on_signal)
            uvicorn.run("gausslab.app:app", host=args.host, port=args.port)
        finally:
            stop_workers(workers)


def _keygen(args: argparse.Namespace) -> None:
    from gausslab.certificates.signing import generate_key_pem

    # O_EXCL: never overwrite a key that may have signed certificates already
    fd = os.open(args.out, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as out:
        out.write(generate_key_pem())
    print(f"wrote {args.out}; set GAUSSLAB_SIGNING_KEY_FILE={args.out}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gausslab", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    commands.add_parser("migrate", help="upgrade the database to the newest schema").set_defaults(
        func=_migrate
    )
    serve = commands.add_parser("serve", help="run the API and the built frontend")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.set_defaults(func=_serve)

    worker = commands.add_parser("worker", help="run a Celery worker")
    worker.add_argument("--queues", help="comma-separated; default: this station, solve, reports")
    worker.add_argument("--concurrency", type=int, default=1,
                        help="a station queue must have 1: one sequence at a time")
    worker.set_defaults(func=_worker)

    sim = commands.add_parser("sim", help="run the virtual lab (emulated instruments)")
    sim.add_argument("--descriptor", help="where to write the station descriptor "
                     "(default: the station file of the settings)")
    sim.add_argument("--acceleration", type=float, default=200.0)
    sim.add_argument("--seed", type=int, default=1)
    sim.add_argument("--preset", help="coil system of the thesis: ptb, niemegk or pruhonice")
    sim.add_argument("--current-sources", choices=["scpi", "modbus"], default="scpi",
                     help="SCPI on serial ports, or Modbus TCP with a watchdog")
    sim.add_argument("--ammeters", choices=["34401a", "3458a"],
                     help="measure the coil currents over shunts (default: none)")
    sim.add_argument("--fluxgate", action="store_true", help="add a fluxgate under test")
    sim.set_defaults(func=_sim)

    demo = commands.add_parser("demo", help="run everything embedded, with the virtual lab")
    demo.add_argument("--host", default="127.0.0.1")
    demo.add_argument("--port", type=int, default=8000)
    demo.add_argument("--acceleration", type=float, default=200.0)
    demo.add_argument("--seed", type=int, default=1)
    demo.set_defaults(func=_demo)

    user = commands.add_parser("user", help="manage users").add_subparsers(
        dest="user_command", required=True
    )
    create = user.add_parser("create", help="create a user; the password is read from stdin")
    create.add_argument("email")
    create.add_argument(
        "--role", required=True,
        choices=["admin", "technician", "reviewer", "signer", "auditor"],
    )
    create.set_defaults(func=_user_create)

    keygen = commands.add_parser("keygen", help="create the Ed25519 key that signs certificates")
    keygen.add_argument("--out", required=True, type=Path,
                        help="the PEM file to write (then set GAUSSLAB_SIGNING_KEY_FILE)")
    keygen.set_defaults(func=_keygen)

    commands.add_parser("seed", help="add the demo data").set_defaults(func=_seed)
    commands.add_parser("openapi", help="print the OpenAPI schema").set_defaults(func=_openapi)
    return parser


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
