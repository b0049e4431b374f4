"""Processor-in-the-loop on an emulated Cortex-M4F (QEMU mps2-an386, semihosting)."""
