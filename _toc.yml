format: jb-book
root: index
parts:
  - caption: The model
    chapters:
      - file: model
      - file: solo-flyer
  - caption: Separation-preserving flapping
    chapters:
      - file: in-phase
      - file: out-of-phase
      - file: harmonics
      - file: leader-harmonics
  - caption: Stability and spacing
    chapters:
      - file: stability
      - file: chains
      - file: equilibria
  - caption: Beyond the paper
    chapters:
      - file: drag-law
  - caption: Numerical methods
    chapters:
      - file: formulations
  - caption: Checking the paper
    chapters:
      - file: errata
