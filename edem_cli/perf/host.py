"""What a benchmark ran on, for its report: figures from different processors do not compare."""

from __future__ import annotations

import os
import platform
import resource


def processor_from_cpuinfo(text: str) -> str | None:
    """'model name (family F model M, N MHz)' from the first processor block of a Linux
    /proc/cpuinfo; None when the text has no model name. Virtual machines often report a
    bare vendor name ('AMD EPYC'), so the family and model numbers tell the generation
    apart (AMD family 23 is Zen 1 and 2, family 25 Zen 3 and 4)."""
    fields: dict[str, str] = {}
    for line in text.splitlines():
        if not line.strip():
            if fields:
                break
            continue
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), value.strip())
    name = fields.get("model name")
    if not name:
        return None
    details = []
    if "cpu family" in fields and "model" in fields:
        details.append(f"family {fields['cpu family']} model {fields['model']}")
    if "cpu MHz" in fields:
        details.append(f"{float(fields['cpu MHz']):.0f} MHz")
    return f"{name} ({', '.join(details)})" if details else name


def describe_host() -> str:
    """Processor, architecture and core count of this machine, in one line."""
    processor = None
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            processor = processor_from_cpuinfo(handle.read())
    except OSError:
        pass
    processor = processor or platform.processor() or "unknown processor"
    return f"{processor}, {platform.machine()}, {os.cpu_count()} cores"


def peak_memory_gb() -> float:
    """The process's peak resident set so far (GB; Linux reports kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
