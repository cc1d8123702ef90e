-- Drives tdl-lsp from a real Neovim (0.7 and later), headless:
--   nvim --headless -u NONE -i NONE -n -c "luafile drive.lua"      (TDL_NVIM_CONFIG=config.json)
-- The config (written by tests/lsp/test_nvim.py) says which server to start, which file to open, what
-- to type, and where to ask for completion and a definition. Everything Neovim got is written to
-- config.out as JSON; the pytest test checks it. Neovim only drives: it decides nothing.

local cfg = vim.fn.json_decode(table.concat(vim.fn.readfile(os.getenv("TDL_NVIM_CONFIG")), "\n"))
local out = { events = {}, steps = {} }
local timeout = cfg.timeout_ms or 10000

local function write_out()
  vim.fn.writefile({ vim.fn.json_encode(out) }, cfg.out)
end

local function step(name)
  table.insert(out.steps, name)
end

local function code_of(d)
  if d.code ~= nil then return d.code end
  local lsp_data = d.user_data and d.user_data.lsp
  return lsp_data and lsp_data.code or nil
end

local function diagnostics_of(bufnr)
  local list = {}
  for _, d in ipairs(vim.diagnostic.get(bufnr)) do
    table.insert(list, { code = code_of(d), line = d.lnum, character = d.col, message = d.message })
  end
  table.sort(list, function(a, b) return a.line < b.line or (a.line == b.line and a.character < b.character) end)
  return list
end

local function request(bufnr, method, params)
  local responses, err = vim.lsp.buf_request_sync(bufnr, method, params, timeout)
  if not responses then error(method .. ": " .. tostring(err)) end
  for _, r in pairs(responses) do
    if r.err or r.error then error(method .. ": " .. vim.inspect(r.err or r.error)) end
    return r.result
  end
  return nil
end

local function main()
  local v = vim.version()
  out.nvim = string.format("%d.%d.%d", v.major, v.minor, v.patch)

  local default_publish = vim.lsp.handlers["textDocument/publishDiagnostics"]
  local function observe(config)  -- what this driver records, added to a client's config
    config.handlers = config.handlers or {}
    config.handlers["textDocument/publishDiagnostics"] = function(err, result, ctx, conf)
      table.insert(out.events, { uri = result.uri, version = result.version, count = #result.diagnostics })
      return default_publish(err, result, ctx, conf)
    end
    config.on_exit = function(code, signal)
      out.exit_code = code
      out.exit_signal = signal
    end
    return config
  end

  local client_id
  if cfg.snippet then
    -- The README's own setup, unchanged (as a user's init.lua would run it): the driver only wraps
    -- Neovim's start functions to observe the client the snippet starts.
    vim.cmd("filetype on")  -- a user's Neovim detects file types (-u NONE does not)
    for _, fname in ipairs({ "start", "start_client" }) do
      local original = vim.lsp[fname]
      if original then
        vim.lsp[fname] = function(config, ...)
          local id = original(observe(config), ...)
          client_id = client_id or id
          return id
        end
      end
    end
    dofile(cfg.snippet)
  end

  vim.cmd("edit " .. vim.fn.fnameescape(cfg.file))
  local bufnr = vim.api.nvim_get_current_buf()
  local uri = vim.uri_from_bufnr(bufnr)
  out.uri = uri
  out.filetype = vim.bo[bufnr].filetype

  if cfg.snippet then
    local attached = vim.wait(timeout, function()
      local get = vim.lsp.get_clients or vim.lsp.buf_get_clients
      local clients = vim.lsp.get_clients and get({ bufnr = bufnr }) or get(bufnr)
      return client_id ~= nil and next(clients) ~= nil
    end, 20)
    if not attached then error("the README snippet started no client for " .. cfg.file .. " (filetype '" .. out.filetype .. "')") end
  else
    local config = observe({
      name = "tdl",
      cmd = cfg.cmd,
      root_dir = cfg.root,
      workspace_folders = { { uri = vim.uri_from_fname(cfg.root), name = "example" } },
    })
    if vim.lsp.start_client then
      client_id = vim.lsp.start_client(config)
      if not client_id then error("vim.lsp.start_client failed") end
      vim.lsp.buf_attach_client(bufnr, client_id)
    else -- Neovim without start_client (0.12+): start and attach in one go
      client_id = vim.lsp.start(config, { bufnr = bufnr })
    end
  end
  step("started")

  -- 1. the server's first diagnostics for the opened buffer (pushed, or pulled by newer Neovims)
  local ok = vim.wait(timeout, function()
    for _, e in ipairs(out.events) do
      if e.uri == uri then return true end
    end
    return #vim.diagnostic.get(bufnr) > 0
  end, 20)
  out.initial_diagnostics = diagnostics_of(bufnr)
  out.initial_ok = ok
  step("initial diagnostics")

  -- 2. type a line: Neovim sends the change (incrementally) and gets diagnostics for it
  vim.api.nvim_buf_set_lines(bufnr, cfg.insert_line, cfg.insert_line, false, { cfg.insert_text })
  ok = vim.wait(timeout, function()
    for _, d in ipairs(vim.diagnostic.get(bufnr)) do
      if code_of(d) == cfg.expect_code then return true end
    end
    return false
  end, 20)
  out.edited_ok = ok
  out.edited_diagnostics = diagnostics_of(bufnr)
  out.buffer_line = vim.api.nvim_buf_get_lines(bufnr, cfg.insert_line, cfg.insert_line + 1, false)[1]
  step("edited diagnostics")

  -- 3. completion in the line just typed
  local completion = request(bufnr, "textDocument/completion", {
    textDocument = { uri = uri }, position = cfg.completion,
  })
  local items = completion and (completion.items or completion) or {}
  out.completion = {}
  for _, item in ipairs(items) do
    table.insert(out.completion, { label = item.label, insertText = item.insertText, detail = item.detail })
  end
  step("completion")

  -- 4. go to definition of a reference
  local locations = request(bufnr, "textDocument/definition", {
    textDocument = { uri = uri }, position = cfg.definition,
  }) or {}
  if locations.uri then locations = { locations } end
  out.definition = {}
  for _, loc in ipairs(locations) do
    table.insert(out.definition, { uri = loc.uri or loc.targetUri, line = (loc.range or loc.targetSelectionRange).start.line,
      character = (loc.range or loc.targetSelectionRange).start.character })
  end
  step("definition")

  -- 5. stop the server: shutdown + exit, then it must be gone
  vim.lsp.stop_client(client_id)
  vim.wait(timeout, function() return out.exit_code ~= nil end, 20)
  step("stopped")
end

local ok, err = pcall(main)
if not ok then out.error = tostring(err) end
write_out()
vim.cmd(ok and "qall!" or "cquit! 1")
