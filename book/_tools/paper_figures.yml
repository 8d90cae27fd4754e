# The paper's figures, by number and LaTeX label (the list in ../shared/FIGURES.md; a test
# checks that the two agree whenever that file is present). Titles are short reminders.
- {number: 1, label: modelSchem, title: "Schematic of the flyer-wake model"}
- {number: 2, label: Vn_gamma_d_inphase, title: 'Separation-preserving flapping $V_n(t)$, in phase'}
- {number: 3, label: Vn_gamma_sweep_out_phase, title: 'Separation-preserving flapping $V_n(t)$, out of phase'}
- {number: 4, label: in_phase_out_phase_comparison, title: 'First Fourier amplitude of the limit flapping against $d$'}
- {number: 5, label: StabilityDiagram, title: 'Stability map in $(d,\chi)$ and the stable amplitude ranges'}
- {number: 6, label: EmergentEquilibriumDistances, title: 'Emergent equilibrium gaps $d^*(\chi)$ and $V_n(t)$ at $d^*$'}
- {number: 7, label: VnHighHarmonics, title: '$V_n(t)$ for the two-frequency leader'}
- {number: 8, label: CkFunctionofD, title: '$\lvert c_1\rvert$, $\lvert c_2\rvert$ of the limit flapping against $d$, two-frequency leader'}
- {number: 9, label: U1velocities, title: "Solo-flyer speed against four approximations"}
- {number: 10, label: U1FFT, title: "Spectrum of the solo-flyer speed"}
- {number: 11, label: t_2_comparison, title: 'Earlier time $t_2$: numerics against first-order asymptotics'}
- {number: 12, label: ConvergenceinN, title: 'Convergence of the Fourier modes of $V_n$ with $n$'}
- {number: 13, label: higher_order_frequencies, title: 'Higher Fourier modes of the limit flapping against $\gamma$'}
- {number: 14, label: numerical_stability, title: "Two flyers started off the equilibrium gap"}
