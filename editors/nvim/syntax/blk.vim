" Syntax highlighting for blk models.
if exists("b:current_syntax")
  finish
endif

syntax keyword blkItem use const block native sim dispersion
syntax keyword blkStatement param in out let state der
syntax keyword blkConditional if then else
syntax keyword blkOperatorWord and or not for when every as from
syntax keyword blkBoolean true false
syntax match blkNumber "\<\d[0-9_]*\(\.\d[0-9_]*\)\=\([eE][+-]\=\d\+\)\=\>"
syntax region blkString start=+"+ skip=+\\.+ end=+"+ oneline
syntax match blkBlockName "\<\u\w*\>"
syntax keyword blkTodo TODO FIXME XXX contained
syntax match blkComment "//.*$" contains=blkTodo
syntax match blkDoc "///.*$"
syntax match blkDoc "//!.*$"
syntax region blkBlockComment start="/\*" end="\*/" contains=blkBlockComment,blkTodo

highlight default link blkItem Keyword
highlight default link blkStatement Statement
highlight default link blkConditional Conditional
highlight default link blkOperatorWord Operator
highlight default link blkBoolean Boolean
highlight default link blkNumber Number
highlight default link blkString String
highlight default link blkBlockName Type
highlight default link blkTodo Todo
highlight default link blkComment Comment
highlight default link blkBlockComment Comment
highlight default link blkDoc SpecialComment

let b:current_syntax = "blk"
