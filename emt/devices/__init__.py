"""One sub-package per device model, each defining ``DEVICE`` (see :mod:`emt.seam`)."""
