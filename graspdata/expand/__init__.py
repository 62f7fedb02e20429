"""The paper's rotation schemes: scene expansion (every 5 deg over 360 deg) and Y-Net crops (every 1 deg over 180 deg).

`graspdata.expand.run.expand` writes either materialised (streamed, bounded memory) or lazy (base images plus
the rotation index, rendered on read by `graspdata.lazyfile.LazyView`). docs/expand.md describes both.
"""
