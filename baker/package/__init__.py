"""From a bake to what ships: :func:`.gather.gather` (pure) builds an
:class:`.asset.AssetPackage` — the material (:mod:`.material`), the data maps, the crack
graph (:mod:`.cracks`) and every file name (:mod:`.profiles`) — checked once, then
serialised by :mod:`baker.formats`."""
