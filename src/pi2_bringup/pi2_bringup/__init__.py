"""The node graph of a learning run: which nodes, with which parameters (:mod:`.graph`)."""
