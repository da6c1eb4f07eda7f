/** The fields of a site (create and edit forms), with the server's message at each. */
import { type FieldMessages, messageFor } from "../api/errors";
import { NumberField } from "../layout/FormFields";
import { TextField } from "../layout/TextField";
import type { SiteFormValues } from "./siteForm";

export function SiteFields(props: {
  idPrefix: string;
  values: SiteFormValues;
  set: (patch: Partial<SiteFormValues>) => void;
  messages: FieldMessages;
}) {
  const { idPrefix: p, values, set, messages } = props;
  return (
    <>
      <TextField id={`${p}-name`} label="Name" value={values.name} required
                 onChange={(name) => set({ name })} error={messageFor(messages, "name")} />
      <TextField id={`${p}-location`} label="Location" value={values.location}
                 onChange={(location) => set({ location })} error={messageFor(messages, "location")}
                 hint="Town, building, room: where to find it." />
      <NumberField id={`${p}-latitude`} label="Latitude (°)" unit="°" value={values.latitude}
                   onChange={(latitude) => set({ latitude })} error={messageFor(messages, "latitude_deg")}
                   hint="Degrees north (south negative), WGS 84." />
      <NumberField id={`${p}-longitude`} label="Longitude (°)" unit="°" value={values.longitude}
                   onChange={(longitude) => set({ longitude })} error={messageFor(messages, "longitude_deg")}
                   hint="Degrees east (west negative)." />
      <NumberField id={`${p}-elevation`} label="Elevation (m)" unit="m" value={values.elevation}
                   onChange={(elevation) => set({ elevation })} error={messageFor(messages, "elevation_m")} />
      <TextField id={`${p}-description`} label="Description" value={values.description} multiline
                 onChange={(description) => set({ description })} error={messageFor(messages, "description")} />
    </>
  );
}
