"""The application: the public Python API, the ``crackbake`` command line, batches,
progress, the preview, presets and the procedural built-in assets."""
