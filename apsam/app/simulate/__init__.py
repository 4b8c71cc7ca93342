"""``apsam simulate`` for devices without streamed runs: :mod:`.device` runs one in memory,
:mod:`.waveform_files` writes its ``waveforms.npz`` / ``.csv`` and plot; :mod:`.network` runs
a network scenario, recorded and streamed in chunks (:mod:`.streaming`)."""
