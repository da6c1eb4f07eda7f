/** The geometry fields of a kind (radius or side, turns) and the site select, shared by the create and edit forms. */
import { useQuery } from "@tanstack/react-query";

import { type FieldMessages, messageFor } from "../api/errors";
import { FieldError, invalidProps, NumberField } from "../layout/FormFields";
import { siteListQuery } from "../sites/queries";
import {
  type CoilSystemKind,
  geometryHint,
  geometrySize,
  geometrySizeLabel,
  type GeometryText,
} from "./coilSystemForm";

export function GeometryFields(props: {
  idPrefix: string;
  kind: string;
  value: GeometryText;
  onChange: (value: GeometryText) => void;
  messages: FieldMessages;
}) {
  const { idPrefix: p, kind, value, onChange, messages } = props;
  const size = geometrySize(kind);
  if (size === null) {
    return (
      <p className="hint span">
        A custom coil system has no standard geometry: no homogeneity map is computed for it.
      </p>
    );
  }
  // a message about the geometry as a whole ("braunbek is circular: radius_m is required") goes at its size
  const sizeError = [messages["geometry"], messageFor(messages, `geometry.${size}`)].filter(Boolean).join("; ") || undefined;
  return (
    <>
      <NumberField id={`${p}-geometry-size`} label={geometrySizeLabel[size]} unit="m" min={0} value={value.size}
                   onChange={(text) => onChange({ ...value, size: text })}
                   error={sizeError}
                   hint={[geometryHint[kind as CoilSystemKind], "Leave blank (with turns) for no homogeneity map."]
                     .filter(Boolean).join(" ")} />
      <NumberField id={`${p}-geometry-turns`} label="Turns per coil" unit="" min={0} value={value.turns}
                   onChange={(text) => onChange({ ...value, turns: text })}
                   error={messageFor(messages, "geometry.turns")}
                   hint="Optional; the kind's standard ampere-turn ratios apply." />
    </>
  );
}

export function SiteSelect(props: {
  id: string;
  value: string;
  onChange: (value: string) => void;
  error: string | undefined;
}) {
  const sites = useQuery(siteListQuery("", 500, 0));
  const known = sites.data?.items ?? [];
  const missing = props.value !== "" && !known.some((s) => String(s.id) === props.value);
  return (
    <>
      <label htmlFor={props.id}>Site</label>
      <div>
        <select id={props.id} className="wide" value={props.value} onChange={(e) => props.onChange(e.target.value)}
                {...invalidProps(props.id, props.error)}>
          <option value="">No site</option>
          {known.map((s) => (
            <option key={s.id} value={String(s.id)}>
              {s.name}
            </option>
          ))}
          {missing && <option value={props.value}>site {props.value}</option>}
        </select>
        {sites.error !== null && <p className="hint">The sites could not be loaded.</p>}
        <FieldError id={props.id} message={props.error} />
      </div>
    </>
  );
}
