"""dualarm: experiments on a dual-arm closed-chain plant FMU with FTSMC and NN-FTSMC controllers."""

__version__ = "0.1.0"
