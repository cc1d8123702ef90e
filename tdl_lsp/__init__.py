"""tdl_lsp: the TDL language server (pygls). LSP types live only in this package."""
