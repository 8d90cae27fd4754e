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
  latex_documents:
    targetname: book.tex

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
    html_show_copyright: false
    nb_merge_streams: true
    nb_render_markdown_format: myst   # Markdown outputs (tables, {doc} links, math) parsed as MyST
    suppress_warnings: ["mystnb.unknown_mime_type", "myst.header"]
