"""`grasp-annotate FILE.h5`: serve the annotator for one unified grasp file until Ctrl-C."""

from __future__ import annotations

import argparse
import contextlib
import signal
import socket
import sys
import threading
from pathlib import Path
from typing import TYPE_CHECKING

from graspdata import __version__
from graspdata.errors import GraspDataError
from graspdata.threads import one_blas_thread

if TYPE_CHECKING:
    from annotate.proposer import ProposalService
    from annotate.session import Session


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="grasp-annotate", description="Create, edit and review grasp rectangles in a browser."
    )
    parser.add_argument("file", help="unified grasp file (.h5)")
    parser.add_argument("--port", type=int, default=8080, help="HTTP port (default 8080; 0 = any free port)")
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    parser.add_argument("--readonly", action="store_true", help="browse only: no edits, nothing written")
    parser.add_argument(
        "--autosave", type=float, default=60.0, metavar="SECONDS",
        help="save unsaved edits every SECONDS (default 60; 0 = only on Save and on exit)",
    )  # fmt: skip
    parser.add_argument(
        "--model", type=Path, metavar="BUNDLE",
        help="show this bundle's ranked grasps as proposals (computed in the background, cached beside FILE)",
    )  # fmt: skip
    parser.add_argument("--top", type=int, default=5, help="proposals per sample with --model (default 5)")
    parser.add_argument(
        "--no-proposal-cache",
        action="store_true",
        help="keep proposals in memory only (no FILE.h5.proposals.jsonl)",
    )
    parser.add_argument("--version", action="version", version=f"graspkit {__version__}")
    return parser


def check_port(host: str, port: int) -> None:
    """Fail clearly when the port cannot be had (viser would silently take the next free one)."""
    if not 0 <= port < 65536:
        raise GraspDataError(f"port {port} is not between 0 (any free port) and 65535")
    try:
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            probe.bind((host, port))
    except OSError as exc:
        reason = "is in use" if exc.errno in (98, 48) else f"cannot be opened ({exc.strerror or exc})"
        raise GraspDataError(f"port {port} on {host} {reason}; choose another with --port") from None


def _terminate(signum, frame) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    one_blas_thread()
    signal.signal(signal.SIGTERM, _terminate)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # also when started in the background (SIG_IGN)
    try:
        return serve(args)
    except GraspDataError as exc:
        print(f"grasp-annotate: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("grasp-annotate: interrupted; the file holds the last complete save", file=sys.stderr)
        return 130


def serve(args: argparse.Namespace) -> int:
    from annotate.app import Annotator  # importing viser takes a while: keep --help and errors fast
    from annotate.session import Session

    check_port(args.host, args.port)
    session = Session(args.file, readonly=args.readonly)
    proposer = start_proposer(args, session) if args.model is not None else None
    annotator = Annotator(session, args.host, args.port, autosave=args.autosave or None, proposer=proposer)
    if args.port and annotator.port != args.port:
        annotator.close(save=False)
        raise GraspDataError(f"port {args.port} on {args.host} is in use; choose another with --port")
    with contextlib.suppress(KeyboardInterrupt):
        print(
            f"grasp-annotate: {args.file} ({len(session.model)} samples) at {annotator.url}  (Ctrl-C to stop)"
        )
        if session.store.notice:
            print(f"grasp-annotate: {session.store.notice}")
        if proposer is not None:
            print(f"grasp-annotate: proposals of model {proposer.model[:12]} ({args.model}), "
                  f"{proposer.pending()} samples to compute")  # fmt: skip
        sys.stdout.flush()
        threading.Event().wait()
    report = annotator.close()
    if report is not None:
        print(f"grasp-annotate: saved {report.samples} edited samples on exit", flush=True)
    return 0


def start_proposer(args: argparse.Namespace, session: Session) -> ProposalService:
    """The background proposer of --model (annotate.proposer); a one-line error when the model does not load."""
    from annotate.proposer import ProposalService

    if args.top < 1:
        raise GraspDataError(f"--top must be at least 1, not {args.top}")
    if not args.model.is_dir():
        raise GraspDataError("no such bundle directory (make one with grasp-train bundle)", args.model)
    store = session.store
    try:
        return ProposalService(args.model, store.path, session.model.ids, args.top, not args.no_proposal_cache,
                               digest=store.digest, readonly=session.readonly)  # fmt: skip
    except GraspDataError:
        session.close(save=False)
        raise
