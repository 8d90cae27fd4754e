"""Layer 6, figures: the book's style, figure files with provenance, and plots of result objects.
Imports nothing above the model layer except the result objects it is handed."""
