"""The blocks of Fig. 1, one per module, each a Drake ``LeafSystem`` with its ``Add<Block>`` function."""
