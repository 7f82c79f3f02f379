"""lbexp: experiments with the Lyapunov-based (dropout) deep neural network controller."""

__version__ = "0.1.0"
