"""Benchmark: rendering and signing a typical certificate (target ≤ 2 s).

A coil-constant certificate of 50 repetitions with its figure, rendered as PDF, DCC XML
(validated against PTB's schema) and JSON, each hashed and signed with Ed25519 — what
issuing does besides the database. Baselines in the same run: the PDF alone, the DCC
alone with its validation, and the three signatures. The schema set is loaded once per
process; the first certificate a worker issues pays it ("cold"), reported apart.

    .venv/bin/python -m tests.benchmarks.bench_certificate
"""

import hashlib
import os
import platform
import statistics
import time
from dataclasses import replace

os.environ.setdefault("GAUSSLAB_MODE", "test")

import numpy as np

from gausslab.certificates import dcc, signing
from gausslab.certificates.document import RepetitionFigure
from gausslab.certificates.pdf import render_pdf
from gausslab.certificates.service import render_files
from tests.certificates.test_dcc import DOCUMENT

REPEATS = 20


def typical_document():
    rng = np.random.default_rng(1)
    values = 46498.065 + rng.normal(0, 0.3, 50)
    figure = RepetitionFigure("Coil constant per repetition, their mean and ±U (k = 2.01)",
                              "nT/A", tuple(120.0 * np.arange(50)), tuple(values.tolist()),
                              float(values.mean()), 0.094)
    return replace(DOCUMENT, figures=(figure,))


def issue(document) -> None:
    files = render_files(document)
    key = signing.signing_key()
    for content in (files.pdf, files.dcc_xml, files.json_document):
        hashlib.sha256(content).hexdigest()
        key.sign(content)


def timed(fn, *args) -> list[float]:
    out = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        fn(*args)
        out.append(time.perf_counter() - start)
    return out


def main() -> None:
    document = typical_document()
    start = time.perf_counter()
    issue(document)  # loads the schema set
    cold = time.perf_counter() - start
    key = signing.signing_key()
    files = render_files(document)
    results = {
        "issue: 3 renderings + DCC validation + 3 hashes and signatures": timed(issue, document),
        "baseline: PDF alone": timed(render_pdf, document),
        "baseline: DCC XML + schema validation": timed(
            lambda d: dcc.dcc_problems(dcc.render_dcc(d)), document),
        "baseline: 3 Ed25519 signatures": timed(
            lambda: [key.sign(c) for c in (files.pdf, files.dcc_xml, files.json_document)]),
    }
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}; PDF {len(files.pdf)} B, DCC "
          f"{len(files.dcc_xml)} B")
    print(f"cold (first certificate of a process, schema load included): {cold * 1e3:.0f} ms")
    total = statistics.median(results["issue: 3 renderings + DCC validation + 3 hashes and "
                                      "signatures"])
    for name, times in results.items():
        median = statistics.median(times)
        print(f"{name}: median {median * 1e3:.1f} ms, best {min(times) * 1e3:.1f} ms "
              f"({median / total:.2f} of the issue)")
    print(f"target 2 s: the issue takes {total / 2.0:.3f} of it")


if __name__ == "__main__":
    main()
