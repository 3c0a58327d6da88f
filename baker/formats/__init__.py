"""File formats: images (the only OpenImageIO importer), glTF and USD readers, writers
and validators (the only pxr importers), the crack and manifest records, and the one
temp-then-rename module (:mod:`.atomic`)."""
