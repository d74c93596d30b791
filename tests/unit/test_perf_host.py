"""The benchmark report names the processor it ran on."""

from edem_cli.perf.host import describe_host, processor_from_cpuinfo

CPUINFO = """processor\t: 0
vendor_id\t: AuthenticAMD
cpu family\t: 25
model\t\t: 1
model name\t: AMD EPYC
cpu MHz\t\t: 2445.412

processor\t: 1
vendor_id\t: AuthenticAMD
cpu family\t: 23
model\t\t: 49
model name\t: Other
cpu MHz\t\t: 1999.999
"""


def test_first_processor_block_with_family_model_and_clock():
    assert processor_from_cpuinfo(CPUINFO) == "AMD EPYC (family 25 model 1, 2445 MHz)"


def test_missing_fields_are_left_out():
    assert processor_from_cpuinfo("model name\t: Some CPU\n") == "Some CPU"
    assert processor_from_cpuinfo("processor\t: 0\nBogoMIPS\t: 50\n") is None


def test_host_line_has_cores():
    assert describe_host().endswith(" cores")
