title: "Flapping strategies for flying formations — an executable paper"
author: "the flapping-formations team"
copyright: "2026"
only_build_toc_files: true
exclude_patterns: ["_build", "**.ipynb_checkpoints", "*-notebooks"]

execute:
  execute_notebooks: "off"

parse:
  myst_enable_extensions:
    - dollarmath
    - amsmath
    - colon_fence
    - deflist
    - substitution

html:
  use_download_button: true
  use_repository_button: false
  use_issues_button: false
  home_page_in_navbar: true

launch_buttons:
  notebook_interface: ""
  binderhub_url: ""
  colab_url: ""
  thebe: false

latex:
  # make pdf: XeLaTeX (the pages carry Unicode: Greek letters, dashes) through Sphinx's own LaTeX
  # writer; sphinx-jupyterbook-latex's class needs bbm.sty, which Debian ships only in the large
  # texlive-fonts-extra
  latex_engine: xelatex
  use_jupyterbook_latex: false
  latex_documents:
    targetname: book.tex

bibtex_bibfiles:
  - references.bib
  - references-beyond.bib

sphinx:
  extra_extensions:
    - sphinx-mathjax-offline
  config:
    # Jupyter Book's default extensions without sphinx_thebe (which would put a CDN
    # script URL, unpkg.com/thebe, on every page); MathJax 3 is served from _static.
    extensions:
      - sphinx_togglebutton
      - sphinx_copybutton
      - myst_nb
      - jupyter_book
      - sphinx_comments
      - sphinx_external_toc
      - sphinx.ext.intersphinx
      - sphinx_design
      - sphinx_book_theme
      - sphinx-mathjax-offline
      - sphinx_multitoc_numbering       # one numbering of sections and figures across the parts
      - sphinx.ext.autodoc              # the API reference page, from the docstrings
      - sphinx.ext.napoleon
      - sphinxcontrib.bibtex            # the paper's references (book/references.bib, from its source)
      - paperrefs                       # book/_tools/paperrefs.py: the paper's own numbers
      - sphinx_tippy                    # hover previews of references (figures, equations, sections)
      - pdfbook                         # book/_tools/pdfbook.py: the PDF shows and numbers what the HTML does
    html_show_copyright: false
    latex_use_xindy: false              # make pdf: the index through makeindex (xindy is not in Debian's TeX set used)
    latex_domain_indices: false         # no Python module index in the PDF (the HTML has none in its pages either)
    # a signature longer than this is written one parameter a line (a long one would not break on paper)
    maximum_signature_line_length: 96
    latex_elements:
      # Sphinx would title the contents page with the first part's caption
      tableofcontents: "\\renewcommand{\\contentsname}{Contents}\\sphinxtableofcontents"
      # no general index on paper: its entries are the API's dotted names, which cannot break in its two
      # columns (about 400 overfull lines); the HTML keeps the searchable index
      printindex: ""
      preamble: |
        \makeatletter
        % the bibliography is the body of the References chapter (pdfbook keeps it there), not a chapter of its own
        \renewenvironment{sphinxthebibliography}[1]{\let\chapter\@gobbletwo\begin{thebibliography}{#1}}{\end{thebibliography}}
        % tables in a smaller type, so that their columns fit the text width
        \let\bookattablestart\sphinxattablestart\def\sphinxattablestart{\small\bookattablestart}
        \let\bookatlongtablestart\sphinxatlongtablestart\def\sphinxatlongtablestart{\small\bookatlongtablestart}
        % a paragraph may stretch its spaces a little more rather than run a long name into the margin
        \setlength{\emergencystretch}{2em}
        % a line may break after an underscore (long names in the text, in table cells, in signatures)
        \DeclareRobustCommand{\_}{\ifmmode\nfss@text{\textunderscore}\else\textunderscore\allowbreak\fi}
        \makeatother
    # hover previews, served from _static/vendor (no CDN) and with no lookups on the network
    tippy_js: []                        # book/_static/vendor/popper-tippy.min.js, added by Jupyter Book
    tippy_enable_wikitips: false
    tippy_enable_doitips: false
    tippy_enable_mathjax: true
    tippy_skip_anchor_classes: ["headerlink", "sd-stretched-link", "reference external"]
    # no previews for the API page's links to its own entries (every type in every signature: 1.2 MB of
    # script for targets on the page being read); chapters' links to the API keep theirs
    tippy_skip_urls: ["^#flapping_formations\\."]
    # Figures (Figure 1, 2, ...) and display equations numbered through the whole book
    numfig: true
    numfig_secnum_depth: 0
    numfig_format: {figure: "Figure %s", table: "Table %s", code-block: "Listing %s", section: "Section %s"}
    math_number_all: true
    math_eqref_format: "({number})"
    nitpicky: true                      # every internal reference must resolve (the build runs with -W)
    # ... internal ones: the type words of docstrings ("ndarray, shape (n, m)") are not references
    nitpick_ignore_regex:
      - ["py:class", "(?!flapping_formations\\.).*"]
      - ["py:.*", "(numpy|np|scipy|sympy|sp|matplotlib|mpl|plt|IPython|tqdm)\\..*"]
    autodoc_typehints: none
    autodoc_member_order: bysource
    autodoc_preserve_defaults: true      # defaults as written (wake=ExponentialWake, not the class's repr)
    napoleon_use_param: false
    napoleon_use_rtype: false
    napoleon_preprocess_types: false
    bibtex_default_style: unsrt
    bibtex_reference_style: label
    # publish()'s figures are Markdown (a figure directive) with an HTML fallback for Jupyter:
    # the book takes the Markdown
    nb_mime_priority_overrides:
      - ["html", "text/markdown", 25]
      - ["latex", "text/markdown", 25]
    nb_merge_streams: true
    nb_render_markdown_format: myst   # Markdown outputs (tables, {doc} links, math) parsed as MyST
    suppress_warnings: ["mystnb.unknown_mime_type", "myst.header"]
