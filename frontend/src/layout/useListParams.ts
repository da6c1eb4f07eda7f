import { useSearchParams } from "react-router-dom";

import { offsetOf, withParam } from "./listParams";

/** The URL's list state (see listParams.ts): the params, the page offset and the setters. */
export function useListParams() {
  const [params, setParams] = useSearchParams();
  const set = (key: string, value: string) =>
    setParams((old) => withParam(old, key, value), { replace: key === "q" });
  return { params, offset: offsetOf(params), set, setOffset: (offset: number) => set("offset", String(offset)) };
}
