"""The machine line every benchmark prints first: platform, CPU model, load, Python, torch."""

from __future__ import annotations

import math
import os
import platform
from pathlib import Path

import torch


def machine_info(*extra: str) -> str:
    """One line describing this machine, with ``extra`` items (library versions) appended."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load_avg = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    items = [platform.platform(), cpu, f"cpus {os.cpu_count()}, load {load_avg:.1f}",
             f"python {platform.python_version()}",
             f"torch {torch.__version__}, {torch.get_num_threads()} thread(s)", *extra]
    return "; ".join(items)
